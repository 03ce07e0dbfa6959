"""Bandit environments over a simulated outcome table (and, later, logged data).

These sit above the bandit core: they may know about outcome tables and contexts,
the core only sees the Env functions and a params pytree.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.run import Env, Round


class TableParams(NamedTuple):
    """Arrays of a TableEnv. N instances, S noise seeds, P schedule phases."""

    features: jax.Array  # [N, d] float32 context of each instance
    success: jax.Array  # [N, K, S] bool simulated outcome per action and noise seed
    valid: jax.Array  # [N, K, S] bool (False: that rollout produced NaN)
    mean_loss: jax.Array  # [N, K] float32 1 - success rate over valid seeds
    phase_end: jax.Array  # [P] int32 first round after each phase
    pool: jax.Array  # [P, M] int32 instance indices of each phase (padded)
    pool_size: jax.Array  # [P] int32 valid entries of each row of pool


def make_schedule(
    food: np.ndarray,
    food_names: Sequence[str],
    phases: Sequence[tuple[str | Sequence[str], int]],
    allowed: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Turns [(food or foods, rounds), ...] into phase ends and instance pools.

    Args:
      food: [N] int food index of each instance.
      food_names: names indexed by `food`.
      phases: each phase shows instances of the named food(s) for `rounds` rounds.
      allowed: [N] bool instances that may be shown (e.g. a held-out split).

    Returns:
      (phase_end [P], pool [P, M], pool_size [P]).
    """
    names = list(food_names)
    allowed = np.ones(len(food), bool) if allowed is None else np.asarray(allowed)
    ends, pools = [], []
    total = 0
    for foods, rounds in phases:
        foods = (foods,) if isinstance(foods, str) else tuple(foods)
        unknown = [f for f in foods if f not in names]
        if unknown:
            raise ValueError(
                f"schedule names unknown food(s) {unknown}; known: {names}"
            )
        if int(rounds) < 1:
            raise ValueError(f"phase {foods} must last >= 1 round, got {rounds}")
        ids = [names.index(f) for f in foods]
        members = np.flatnonzero(np.isin(food, ids) & allowed)
        if members.size == 0:
            raise ValueError(f"no instances of {foods} available for the schedule")
        total += int(rounds)
        ends.append(total)
        pools.append(members)
    width = max(len(p) for p in pools)
    pool = np.zeros((len(pools), width), np.int32)
    for i, members in enumerate(pools):
        pool[i, : len(members)] = members
    return (
        np.asarray(ends, np.int32),
        pool,
        np.asarray([len(p) for p in pools], np.int32),
    )


def table_params(
    features: np.ndarray,
    success: np.ndarray,
    valid: np.ndarray,
    schedule: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> TableParams:
    """Validates shapes and builds TableParams (means over valid seeds)."""
    features = np.asarray(features, np.float32)
    success, valid = np.asarray(success, bool), np.asarray(valid, bool)
    if features.ndim != 2 or success.ndim != 3 or success.shape != valid.shape:
        raise ValueError(
            f"features must be [N, d] and success/valid [N, K, S] alike; got "
            f"{features.shape}, {success.shape}, {valid.shape}"
        )
    if features.shape[0] != success.shape[0]:
        raise ValueError(
            f"{features.shape[0]} feature rows but {success.shape[0]} table instances"
        )
    if not np.all(valid.any(axis=2)):
        raise ValueError("some (instance, action) has no valid rollout")
    rate = (success & valid).sum(2) / valid.sum(2)
    phase_end, pool, pool_size = schedule
    return TableParams(
        jnp.asarray(features),
        jnp.asarray(success),
        jnp.asarray(valid),
        jnp.asarray(1.0 - rate, jnp.float32),
        jnp.asarray(phase_end),
        jnp.asarray(pool),
        jnp.asarray(pool_size),
    )


def make_table_env(dim: int, num_arms: int = 6) -> Env:
    """Each round: an instance drawn from the current phase's pool, its context,
    and the binary outcome of the chosen action under a drawn noise seed.

    Phases repeat cyclically when the horizon outlasts the schedule.
    """

    def reset(key, params):
        del key, params
        return ()

    def observe(key, params: TableParams, state, t):
        del state
        cycle = t % params.phase_end[-1]
        phase = jnp.searchsorted(params.phase_end, cycle, side="right")
        slot = jax.random.randint(key, (), 0, params.pool_size[phase], jnp.int32)
        inst = params.pool[phase, slot]
        return Round(params.features[inst], params.mean_loss[inst], inst)

    def loss(key, params: TableParams, state, rnd: Round, action):
        del state
        valid = params.valid[rnd.info, action]
        seed = jax.random.categorical(key, jnp.where(valid, 0.0, -jnp.inf))
        return 1.0 - params.success[rnd.info, action, seed].astype(jnp.float32)

    return Env(num_arms, dim, reset, observe, loss)
