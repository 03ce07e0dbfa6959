"""Warm-start statistics from logged data of previously seen foods."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from mjx_bite.bandits.base import Prior


def prior_from_data(
    contexts: np.ndarray,
    actions: np.ndarray,
    losses: np.ndarray,
    propensities: np.ndarray | None = None,
    num_arms: int = 6,
    bias: bool = True,
) -> Prior:
    """Sums logged observations into per-arm ridge statistics, weighted by 1/p.

    Accumulates in float64 and returns float32, so that many rows do not lose
    precision before the learner sees them.

    Args:
      contexts: [n, d] raw contexts (without the bias feature).
      actions: [n] int actions in [0, num_arms).
      losses: [n] observed losses.
      propensities: [n] logging probabilities in (0, 1]; None means 1.
      num_arms: K.
      bias: prepend the constant-1 feature, as the learners do.

    Returns:
      Prior(xx [K, d', d'], xc [K, d']).
    """
    if not (isinstance(num_arms, int | np.integer) and num_arms >= 1):
        raise ValueError(f"num_arms must be a positive integer, got {num_arms!r}")
    x = np.asarray(contexts, np.float64)
    a = np.asarray(actions)
    c = np.asarray(losses, np.float64)
    n = x.shape[0] if x.ndim == 2 else -1
    if x.ndim != 2:
        raise ValueError(f"contexts must be [n, d], got shape {x.shape}")
    if a.shape != (n,) or c.shape != (n,):
        raise ValueError(
            f"actions {a.shape} and losses {c.shape} must both be [{n}] like contexts"
        )
    p = np.ones(n) if propensities is None else np.asarray(propensities, np.float64)
    if p.shape != (n,):
        raise ValueError(f"propensities must be [{n}], got {p.shape}")
    if (
        not np.issubdtype(a.dtype, np.integer)
        or a.min(initial=0) < 0
        or (a.max(initial=0) >= num_arms)
    ):
        raise ValueError(f"actions must be integers in [0, {num_arms})")
    if np.any(~(p > 0)) or np.any(p > 1):
        raise ValueError("propensities must lie in (0, 1]")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(c))):
        raise ValueError("contexts and losses must be finite")
    if bias:
        x = np.concatenate([np.ones((n, 1)), x], axis=1)
    onehot = np.eye(num_arms)[a] / p[:, None]  # [n, K] weights per arm
    xx = np.einsum("nk,ni,nj->kij", onehot, x, x)
    xc = np.einsum("nk,n,ni->ki", onehot, c, x)
    return Prior(xx=jnp.asarray(xx, jnp.float32), xc=jnp.asarray(xc, jnp.float32))
