"""Linear Thompson sampling in loss form, over LinUCB's per-arm ridge statistics.

Each round, theta~_a ~ N(theta_a, v^2 A_a^-1) for every arm (theta_a = A_a^-1 b_a,
the ridge posterior mean) and the learner plays argmin_a theta~_a . x. The arms'
posteriors are independent and only the scores of the current context decide,
so the learner samples the scores themselves,

    s_a = theta_a . x + v sqrt(x^T A_a^-1 x) z_a,   z ~ N(0, I_K) from its own key,

which have exactly the law of theta~_a . x: the decision is the same random
variable as with a sampled theta~_a, without a Cholesky factor of A_a^-1 (no
factorisation ever, not even at refresh). Cost per round: LinUCB's (one pass over
the K inverses, u_a = A_a^-1 x, and one rewritten arm) plus K normal draws and a
K x K x 24 quadrature for the propensity (below). `sample_theta` draws a full
theta~ [K, d'] from the Cholesky factor, O(K d'^3), for inspection and tests.

v is `Hyper.alpha` (both are exploration scales, so sweeps keep one alpha axis);
v = 0 is greedy ridge regression. The statistics, updates (weight 1, as LinUCB)
and write-back options (update_form, including "deferred", and the pooled form)
are LinUCB's, so the learner runs wherever LinUCB runs.

`select` returns the probability of the action it drew, P(argmin_a s_a = a),
integrated over z_a with Gauss-Hermite quadrature (24 nodes) of
prod_{b != a} P(s_b > s_a).

References:
  Agrawal and Goyal. "Thompson Sampling for Contextual Bandits with Linear
  Payoffs", ICML 2013.
"""

from __future__ import annotations

import inspect
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr

from mjx_bite.bandits import deferred, linucb
from mjx_bite.bandits.base import Bandit, Hyper, augment

_NODES, _WEIGHTS = np.polynomial.hermite_e.hermegauss(24)
_WEIGHTS = _WEIGHTS / np.sqrt(2.0 * np.pi)  # E_z[f(z)] ~ sum_i w_i f(z_i)


def argmin_probability(mean: jax.Array, scale: jax.Array, arm: jax.Array) -> jax.Array:
    """P(argmin_b (mean_b + scale_b z_b) = arm) for independent z_b ~ N(0, 1).

    Args:
      mean: [K] score means.
      scale: [K] score standard deviations (>= 0; 0 makes that score fixed).
      arm: [] int32.

    Returns:
      [] float32 in (0, 1].
    """
    nodes = jnp.asarray(_NODES, jnp.float32)
    weights = jnp.asarray(_WEIGHTS, jnp.float32)
    s_arm = mean[arm] + scale[arm] * nodes  # [Q] the arm's score at each node
    gap = mean[:, None] - s_arm[None, :]  # [K, Q]
    # P(s_b > s) = Phi((mean_b - s) / scale_b); a fixed score is a step at s,
    # and an exact tie goes to the lower index (as argmin breaks it)
    arms = jnp.arange(mean.shape[0])
    ahead = (arms[:, None] > arm).astype(jnp.float32)
    fixed = jnp.where(gap > 0, 1.0, jnp.where(gap == 0, ahead, 0.0))
    spread = scale[:, None] > 0
    z = gap / jnp.where(spread, scale[:, None], 1.0)
    beat = jnp.where(spread, ndtr(z), fixed)
    beat = jnp.where((arms != arm)[:, None], beat, 1.0)  # [K, Q]
    prob = jnp.sum(weights * jnp.prod(beat, axis=0))
    return jnp.clip(prob, jnp.float32(1e-12), 1.0).astype(jnp.float32)


def make_lints(num_arms: int, dim: int, **options: Any) -> Bandit:
    """Makes a linear Thompson sampling learner (reads alpha as v, and reg).

    Args:
      num_arms: K.
      dim: raw context width d.
      **options: the static options of `linucb.make_linucb` (bias, refactor,
        update_form, deferred_slots), whose state and update LinTS keeps.

    Returns:
      A Bandit whose state is `linucb.LinUCBState`.
    """
    base = linucb.make_linucb(num_arms, dim, **options)
    resolved = dict(base.options)
    bias, is_deferred = resolved["bias"], resolved["update_form"] == "deferred"

    def select(
        key: jax.Array, state: linucb.LinUCBState, x: jax.Array, hp: Hyper
    ) -> tuple[jax.Array, jax.Array]:
        score, mean, scale = _scores(key, state, x, hp, num_arms, bias, is_deferred)
        action = jnp.argmin(score).astype(jnp.int32)
        return action, argmin_probability(mean, scale, action)

    return base._replace(name="lints", select=select)


# The registry reads a factory's options from its signature: LinTS takes LinUCB's.
make_lints.__signature__ = inspect.signature(linucb.make_linucb)


def _scores(key, state, x, hp, num_arms, bias, is_deferred):
    x = augment(x, bias)
    u = jnp.einsum("kij,j->ki", state.a_inv, x)  # [K, d'] A_a^-1 x
    if is_deferred:  # the inverses lag; the buffer holds the difference
        u = deferred.corrected_products(u, state.pending, x, num_arms)
    mean = jnp.einsum("kj,kj->k", state.b, u)
    var = jnp.maximum(jnp.einsum("kj,j->k", u, x), 0.0)  # x^T A_a^-1 x
    scale = jnp.asarray(hp.alpha, jnp.float32) * jnp.sqrt(var)
    noise = jax.random.normal(key, (num_arms,), jnp.float32)
    return mean + scale * noise, mean, scale


def sample_scores(
    key: jax.Array, bandit: Bandit, state: linucb.LinUCBState, x: jax.Array, hp: Hyper
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The scores `select` draws with `key`: (s [K], mean [K], sd [K]) float32.

    s_a = theta_a.x + sd_a z_a with sd_a = v sqrt(x^T A_a^-1 x), z ~ N(0, I_K).
    """
    opts = dict(bandit.options)
    deferred_form = opts["update_form"] == "deferred"
    return _scores(key, state, x, hp, bandit.num_arms, opts["bias"], deferred_form)


def sample_theta(
    key: jax.Array, bandit: Bandit, state: linucb.LinUCBState, hp: Hyper
) -> jax.Array:
    """theta~ [K, d'] ~ N(theta_a, v^2 A_a^-1) per arm, from the Cholesky factor.

    Not used by `select` (which samples the scores directly); O(K d'^3).
    """
    a_inv = state.a_inv
    if state.pending is not None:  # the buffered corrections applied
        a_inv = deferred.flush(a_inv, state.pending)[0]
    chol = jnp.linalg.cholesky(a_inv)  # [K, d', d'] lower, L L^T = A^-1
    z = jax.random.normal(key, state.b.shape, jnp.float32)
    noise = jnp.einsum("kij,kj->ki", chol, z)
    return bandit.theta(state) + jnp.asarray(hp.alpha, jnp.float32) * noise
