"""Off-policy estimators (DM, IPS, DR) of a target policy's expected loss.

`estimate` follows the Open Bandit Pipeline's DirectMethod, InverseProbabilityWeighting
and DoublyRobust (`estimate_policy_value` with position=None, no clipping, no
self-normalisation), with reward read as loss. `bias_variance` measures bias and
variance of the DM and DR imputations of the published simulator against a ground
truth, vmapped over repetitions.

References:
  Dudik, Langford and Li, "Doubly Robust Policy Evaluation and Learning" (ICML 2011).
  Saito, Aihara, Matsutani and Narita, "Open Bandit Dataset and Pipeline: Towards
  Realistic and Reproducible Off-Policy Evaluation" (NeurIPS 2021 Datasets).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.imputation import impute_arrays

METHODS = ("dm", "ips", "dr")


class Interval(NamedTuple):
    """A point estimate with a percentile-bootstrap confidence interval."""

    value: float  # the point estimate (as without bootstrap)
    ci_low: float
    ci_high: float


def _vector(name, v, n, integer=False):
    if v is None:
        raise ValueError(f"{name} is required")
    v = np.asarray(v)
    if v.ndim != 1 or (n is not None and v.shape[0] != n):
        raise ValueError(f"{name} must have shape [n] with n={n}, got {v.shape}")
    if v.dtype.kind not in ("biu" if integer else "biuf"):
        raise ValueError(f"{name} must be {'integer' if integer else 'numeric'}")
    if not integer and not np.isfinite(v).all():
        raise ValueError(
            f"{name} has NaN or inf at row {np.flatnonzero(~np.isfinite(v))[0]}"
        )
    return v if integer else v.astype(np.float64)


def _check(
    method,
    actions=None,
    losses=None,
    propensities=None,
    target_probs=None,
    loss_hat=None,
):
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if target_probs is None:
        raise ValueError("target_probs [n, K] is required")
    pi = np.asarray(target_probs)
    if pi.ndim != 2 or pi.shape[0] == 0 or pi.shape[1] == 0:
        raise ValueError(
            f"target_probs must have shape [n, K] with n, K > 0, got {pi.shape}"
        )
    if pi.dtype.kind not in "biuf" or not np.isfinite(pi).all() or (pi < 0).any():
        raise ValueError("target_probs must be finite and non-negative")
    pi = pi.astype(np.float64)
    sums = pi.sum(axis=1)
    if not np.allclose(sums, 1.0, rtol=0.0, atol=1e-6):
        row = int(np.flatnonzero(~np.isclose(sums, 1.0, rtol=0.0, atol=1e-6))[0])
        raise ValueError(
            f"target_probs rows must sum to 1; row {row} sums to {sums[row]}"
        )
    n, k = pi.shape
    out = {"target_probs": pi}
    if method in ("ips", "dr"):
        a = _vector("actions", actions, n, integer=True)
        if ((a < 0) | (a >= k)).any():
            raise ValueError(f"actions must lie in 0..{k - 1} (K from target_probs)")
        p = _vector("propensities", propensities, n)
        if ((p <= 0) | (p > 1)).any():
            raise ValueError("propensities must lie in (0, 1]")
        out.update(actions=a, losses=_vector("losses", losses, n), propensities=p)
    if method in ("dm", "dr"):
        if loss_hat is None:
            raise ValueError(f"loss_hat [n, K] is required for {method!r}")
        q = np.asarray(loss_hat)
        if q.shape != (n, k):
            raise ValueError(
                f"loss_hat must have shape {(n, k)} like target_probs, got {q.shape}"
            )
        if q.dtype.kind not in "biuf" or not np.isfinite(q).all():
            raise ValueError("loss_hat must be finite numbers")
        out["loss_hat"] = q.astype(np.float64)
    return out


def round_estimates(method: str, **data: np.ndarray | None) -> np.ndarray:
    """Per-round terms whose mean is the estimate (validated; float64).

    dm:  sum_a pi(a|x_i) q(x_i, a) / sum_a pi(a|x_i)
    ips: pi(a_i|x_i) / p_i * l_i
    dr:  dm_i + pi(a_i|x_i) / p_i * (l_i - q(x_i, a_i))

    Args:
      method: "dm", "ips" or "dr".
      **data: actions, losses, propensities, target_probs and loss_hat, as
        `estimate` takes them (by keyword).

    Returns:
      [n] float64.
    """
    return _terms(method, _check(method, **data))


def _terms(method: str, v: dict[str, np.ndarray]) -> np.ndarray:
    """round_estimates on the arrays `_check` returned."""
    pi = v["target_probs"]
    rows = np.arange(pi.shape[0])
    terms = np.zeros(pi.shape[0])
    if method in ("dm", "dr"):
        terms = (pi * v["loss_hat"]).sum(1) / pi.sum(1)  # np.average over arms
    if method in ("ips", "dr"):
        a = v["actions"]
        weight = pi[rows, a] / v["propensities"]
        residual = v["losses"] - (v["loss_hat"][rows, a] if method == "dr" else 0.0)
        terms = terms + weight * residual
    return terms


@functools.partial(jax.jit, static_argnums=(2,))
def _bootstrap_means(key: jax.Array, centred: jax.Array, num_samples: int) -> jax.Array:
    n = centred.shape[0]

    def one(key_sample):
        idx = jax.random.randint(key_sample, (n,), 0, n)
        return centred[idx].mean()

    return jax.lax.map(one, jax.random.split(key, num_samples), batch_size=64)


def estimate(
    method: str,
    actions: np.ndarray | None = None,
    losses: np.ndarray | None = None,
    propensities: np.ndarray | None = None,
    target_probs: np.ndarray | None = None,
    loss_hat: np.ndarray | None = None,
    bootstrap: int = 0,
    key: jax.Array | None = None,
    confidence: float = 0.95,
) -> float | Interval:
    """Estimates the target policy's expected loss from logged data.

    Args:
      method: "dm" (needs target_probs, loss_hat), "ips" (actions, losses,
        propensities, target_probs) or "dr" (all of them).
      actions: [n] int logged actions in 0..K-1.
      losses: [n] observed losses.
      propensities: [n] logging probability of each logged action, in (0, 1].
      target_probs: [n, K] target policy's action probabilities per row.
      loss_hat: [n, K] loss model (e.g. `imputation.impute_dm`).
      bootstrap: number of bootstrap resamples of the rounds; 0 for none.
      key: typed PRNG key, required when bootstrap > 0.
      confidence: level of the percentile interval, in (0, 1).

    Returns:
      The estimate as a float (float64 arithmetic), or with bootstrap > 0 an
      Interval(value, ci_low, ci_high) whose bounds are percentiles of the bootstrap
      means (as OBP's estimate_interval, which reports their mean instead of value).
    """
    if not isinstance(bootstrap, int | np.integer) or bootstrap < 0:
        raise ValueError(f"bootstrap must be a non-negative int, got {bootstrap!r}")
    if bootstrap and key is None:
        raise ValueError("bootstrap > 0 needs an explicit key")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    v = _check(method, actions, losses, propensities, target_probs, loss_hat)
    terms = _terms(method, v)
    value = float(terms.mean())
    if not bootstrap:
        return value
    # Resample in float32 around the estimate, so the bounds keep float64 accuracy.
    centred = jnp.asarray(terms - value, jnp.float32)
    means = np.asarray(_bootstrap_means(key, centred, int(bootstrap)), np.float64)
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(means, [tail, 100.0 - tail])
    return Interval(value, value + float(low), value + float(high))


class _Moments(NamedTuple):
    total: jax.Array  # [2, n, K] sum over reps of (imputed - true), DM then DR
    total_sq: jax.Array  # [2, n, K] sum of squares


def _one_rep(key, mean_loss, food_id, target_probs, num_foods):
    """One logged dataset on fixed rows: (values [3] dm/ips/dr, errors [2, n, K])."""
    n, k = mean_loss.shape
    key_action, key_loss = jax.random.split(key)
    action = jax.random.randint(key_action, (n,), 0, k)
    mu_obs = jnp.take_along_axis(mean_loss, action[:, None], axis=1)[:, 0]
    loss = jax.random.bernoulli(key_loss, mu_obs).astype(mean_loss.dtype)
    propensity = jnp.full((n,), 1.0 / k, mean_loss.dtype)
    dm, dr = impute_arrays(food_id, action, loss, propensity, num_foods, k)
    pi_obs = jnp.take_along_axis(target_probs, action[:, None], axis=1)[:, 0]
    values = jnp.stack(
        [
            (target_probs * dm).sum(1).mean(),
            (pi_obs / propensity * loss).mean(),
            (target_probs * dr).sum(1).mean(),
        ]
    )
    return values, jnp.stack([dm - mean_loss, dr - mean_loss])


@functools.partial(jax.jit, static_argnums=(4, 5, 6))
def _study_one_size(
    key, mean_loss, food_id, target_probs, num_foods, num_chunks, chunk
):
    one = functools.partial(_one_rep, num_foods=num_foods)
    batch = jax.vmap(one, in_axes=(0, None, None, None))

    def step(carry: _Moments, keys):
        values, err = batch(keys, mean_loss, food_id, target_probs)
        carry = _Moments(carry.total + err.sum(0), carry.total_sq + (err * err).sum(0))
        return carry, values

    zeros = jnp.zeros((2, *mean_loss.shape), mean_loss.dtype)
    keys = jax.random.split(key, num_chunks * chunk).reshape(num_chunks, chunk)
    moments, values = jax.lax.scan(step, _Moments(zeros, zeros), keys)
    return values.reshape(num_chunks * chunk, 3), moments


def bias_variance(
    key: jax.Array,
    mean_loss: np.ndarray,
    food: np.ndarray,
    target_probs: np.ndarray,
    sizes: Sequence[int],
    num_reps: int = 1000,
    chunk: int = 50,
) -> dict[str, np.ndarray]:
    """Bias and variance of DM, IPS and DR policy values and imputed loss vectors.

    For each size n, n rows are drawn once from the N instances (uniformly, with
    replacement); every repetition then logs them anew under uniform logging
    (actions 1/K, Bernoulli losses) and imputes DM and DR loss vectors from that
    dataset alone, as the published simulator does. Bias is measured against the
    rows' true value (1/n) sum_i sum_a pi(a|i) mean_loss[i, a], so it is the
    estimators' own bias given the rows. DM averages per food, so it is biased
    wherever expected losses vary within a food (herding); DR corrects that.

    Args:
      key: typed PRNG key.
      mean_loss: [N, K] true expected loss of each instance and action, in [0, 1].
      food: [N] int food id of each instance (or any labels; mapped to 0..F-1).
      target_probs: [N, K] the fixed target policy per instance.
      sizes: logged-data sizes n (one compile each).
      num_reps: repetitions per size (rounded up to a multiple of `chunk`), vmapped
        `chunk` at a time inside one scan.
      chunk: repetitions per vmapped batch (memory ~ chunk * n * K * 4 floats).

    Returns:
      Columns (numpy arrays, one entry per size and estimator): n, estimator,
      num_reps, true_value, mean, bias, bias_se, sd, rmse, and for the imputed
      vectors (NaN for ips) vec_bias_rms (root mean square over rows and arms of the
      per-entry bias, corrected for Monte Carlo noise) and vec_sd (root mean of the
      per-entry variances).
    """
    mean_loss = np.asarray(mean_loss, np.float32)
    target_probs = np.asarray(target_probs, np.float32)
    n_inst, k = mean_loss.shape
    if target_probs.shape != (n_inst, k) or np.asarray(food).shape != (n_inst,):
        raise ValueError("mean_loss, target_probs must be [N, K] and food [N]")
    if not ((mean_loss >= 0) & (mean_loss <= 1)).all():
        raise ValueError("mean_loss must lie in [0, 1]")
    if not np.allclose(target_probs.sum(1), 1.0, atol=1e-5) or (target_probs < 0).any():
        raise ValueError("target_probs rows must be probability vectors")
    if not sizes or min(sizes) < 1 or num_reps < 2 or chunk < 1:
        raise ValueError("sizes must be >= 1, num_reps >= 2, chunk >= 1")
    names, food_id = np.unique(np.asarray(food), return_inverse=True)
    num_chunks = -(-num_reps // chunk)
    rows_out = []
    for n in sizes:  # structural: each size is its own shape
        key_rows, key_reps = jax.random.split(jax.random.fold_in(key, n))
        rows = np.asarray(jax.random.randint(key_rows, (n,), 0, n_inst))
        mu, pi = mean_loss[rows], target_probs[rows]
        values, moments = jax.device_get(
            _study_one_size(
                key_reps,
                jnp.asarray(mu),
                jnp.asarray(food_id[rows], jnp.int32),
                jnp.asarray(pi),
                names.size,
                num_chunks,
                chunk,
            )
        )
        truth = float((pi.astype(np.float64) * mu).sum(1).mean())
        rows_out += _summarise(n, truth, values.astype(np.float64), moments)
    return {c: np.asarray([r[c] for r in rows_out]) for c in rows_out[0]}


def _summarise(n: int, truth: float, values: np.ndarray, moments: _Moments) -> list:
    """Rows of `bias_variance` for one size from values [R, 3] and error moments."""
    reps = values.shape[0]
    mean_err = moments.total.astype(np.float64) / reps  # [2, n, K]
    var_err = (moments.total_sq / reps - mean_err**2) * reps / (reps - 1)
    # E[mean_err^2] = bias^2 + var / R: subtract the Monte Carlo part.
    bias_sq = np.maximum((mean_err**2 - var_err / reps).mean((1, 2)), 0.0)
    vec = {"dm": 0, "dr": 1}
    out = []
    for j, name in enumerate(METHODS):
        v = values[:, j]
        m = vec.get(name)
        out.append(
            dict(
                n=n,
                estimator=name,
                num_reps=reps,
                true_value=truth,
                mean=v.mean(),
                bias=v.mean() - truth,
                bias_se=v.std(ddof=1) / np.sqrt(reps),
                sd=v.std(ddof=1),
                rmse=np.sqrt(((v - truth) ** 2).mean()),
                vec_bias_rms=np.nan if m is None else np.sqrt(bias_sq[m]),
                vec_sd=np.nan if m is None else np.sqrt(var_err[m].mean()),
            )
        )
    return out
