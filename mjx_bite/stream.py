"""Replay of a full-information stream: the published simulator's form."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite import bandits
from mjx_bite.bandits.base import Hyper, Prior
from mjx_bite.run import Env, Round, check_rows, make_run


class StreamParams(NamedTuple):
    contexts: jax.Array  # [T, d] float32
    losses: jax.Array  # [T, K] float32


class ReplayResult(NamedTuple):
    """Per-round results; a leading [L] axis when any argument was an array."""

    actions: np.ndarray  # [T] int32 chosen arm
    losses: np.ndarray  # [T] float32 loss of the chosen arm
    regret: np.ndarray  # [T] float32 cumulative, against each row's best arm


def make_stream_env(num_rows: int, dim: int, num_arms: int, shuffle: bool) -> Env:
    """Env that shows the rows of a fixed stream, in order or permuted per seed.

    Args:
      num_rows: T.
      dim: d.
      num_arms: K.
      shuffle: draw one permutation of the rows per run (from the run's env key).

    Returns:
      Env whose params are StreamParams and whose state is the row order [T].
    """

    def reset(key, params):
        del params
        if shuffle:
            return jax.random.permutation(key, num_rows).astype(jnp.int32)
        return jnp.arange(num_rows, dtype=jnp.int32)

    def observe(key, params: StreamParams, order, t):
        del key
        row = order[t]
        return Round(params.contexts[row], params.losses[row], row)

    def loss(key, params: StreamParams, order, rnd: Round, action):
        del key, order
        return params.losses[rnd.info, action]

    return Env(num_arms, dim, reset, observe, loss)


def replay(
    algorithm: str,
    contexts,
    losses,
    *,
    alpha=0.05,
    reg=1.0,
    epsilon=0.0,
    gamma=1.0,
    seed=0,
    prior: Prior | None = None,
    strength=float("inf"),
    shuffle: bool = False,
    **options,
) -> ReplayResult:
    """Runs learners over a full-information stream of contexts and loss vectors.

    Array arguments (alpha, reg, epsilon, gamma, seed, strength) broadcast together
    to one [L] axis (zipped, not a Cartesian product) and run as L learners in one
    vmapped, jitted call.

    Args:
      algorithm: a name in bandits.ALGORITHMS.
      contexts: [T, d] raw contexts.
      losses: [T, K] loss of every arm in each row (any reals; lower is better).
      alpha, reg, epsilon, gamma: hyperparameters, scalars or arrays (gamma is the
        discount of dlinucb / degreedy; lints reads alpha as its scale v).
      seed: int or int array; learner randomness (and the permutation if shuffle).
      prior: optional warm start (bandits.prior_from_data).
      strength: the prior's weight in attempts per arm (Hyper.strength), scalar
        or array like the hyperparameters; inf keeps it as built.
      shuffle: permute the rows per seed instead of the given order.
      **options: static options for bandits.make (bias, refactor, ...).

    Returns:
      ReplayResult with [T] arrays, or [L, T] when any argument was an array.
    """
    contexts = np.asarray(contexts, np.float32)
    losses = np.asarray(losses, np.float32)
    check_rows(("contexts", contexts), ("losses", losses), "TK")
    if contexts.shape[0] == 0 or contexts.shape[1] == 0 or losses.shape[1] == 0:
        raise ValueError(
            f"empty stream: contexts {contexts.shape}, losses {losses.shape}"
        )
    if not (np.all(np.isfinite(contexts)) and np.all(np.isfinite(losses))):
        raise ValueError("contexts and losses must be finite")
    if algorithm not in bandits.ALGORITHMS:
        raise ValueError(
            f"unknown algorithm {algorithm!r}; choose from {sorted(bandits.ALGORITHMS)}"
        )
    bandits.validate_hyper(alpha, reg, epsilon, gamma, strength)
    seed_arr = np.asarray(seed)
    if not np.issubdtype(seed_arr.dtype, np.integer):
        raise ValueError(f"seed must be an integer or integer array, got {seed!r}")
    swept = (alpha, reg, epsilon, gamma, strength, seed)
    batched = any(np.ndim(v) > 0 for v in swept)
    shape = np.broadcast_shapes(*(np.shape(v) for v in swept))
    if len(shape) > 1:
        raise ValueError(f"array arguments must be 1-D and broadcastable, got {shape}")
    num = int(np.prod(shape)) if shape else 1
    hyper = bandits.broadcast_hyper(
        Hyper(alpha=alpha, reg=reg, epsilon=epsilon, gamma=gamma, strength=strength),
        num,
    )
    seeds = np.broadcast_to(seed_arr.astype(np.uint32), (num,))
    num_rows, dim = contexts.shape
    fn = _compiled_replay(
        algorithm,
        num_rows,
        dim,
        losses.shape[1],
        bool(shuffle),
        tuple(sorted(options.items())),
    )
    keys = jax.vmap(jax.random.key)(jnp.asarray(seeds))
    metrics = fn(StreamParams(contexts, losses), hyper, keys, prior)
    out = ReplayResult(
        np.asarray(metrics.actions),
        np.asarray(metrics.losses),
        np.asarray(metrics.regret_trace),
    )
    return out if batched else ReplayResult(*(a[0] for a in out))


@functools.lru_cache(maxsize=32)
def _compiled_replay(algorithm, num_rows, dim, num_arms, shuffle, options):
    """One jitted, vmapped runner per stream shape and structural choice, reused
    across replay calls (a new jax.jit per call would compile every time)."""
    bandit = bandits.make_for_runner(algorithm, num_arms, dim, **dict(options))
    env = make_stream_env(num_rows, dim, num_arms, shuffle)
    run = make_run(bandit, env, num_rows, checkpoints=(num_rows,), record=True)
    return jax.jit(jax.vmap(run, in_axes=(None, 0, 0, None)))
