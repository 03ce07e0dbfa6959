"""The table environment's schedule: phases, instance pools, the linear comparator.

Pure NumPy over an outcome table's arrays (no tracing): which instances each phase
may show, which instances every action has a defined expected loss for, and the
best linear policy's arm (the comparator of `regret_linear`).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from mjx_bite.linear_fit import ridge_predict

log = logging.getLogger(__name__)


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


def usable_instances(valid: np.ndarray) -> np.ndarray:
    """[N] bool: every action of the instance has a valid rollout ([N, K, S] in).

    The others have no defined expected loss for some action: they are shown
    to no learner and log nothing.
    """
    return np.asarray(valid).any(axis=2).all(axis=1)


def _drop_undefined(
    pool: np.ndarray, pool_size: np.ndarray, ok: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pools [P, M] without the instances that are not ok ([N] bool)."""
    kept = [p[:n][ok[p[:n]]] for p, n in zip(pool, pool_size)]
    dropped = int(np.sum(pool_size)) - sum(k.size for k in kept)
    if dropped:
        empty = [i for i, k in enumerate(kept) if k.size == 0]
        if empty:
            raise ValueError(
                f"schedule phase(s) {empty}: every instance has an action with no "
                "valid (non-NaN) rollout"
            )
        log.warning(
            "%d schedule entries left out: their instance has an action with no "
            "valid (non-NaN) rollout",
            dropped,
        )
    out = np.zeros((len(kept), max(k.size for k in kept)), np.int32)
    for i, k in enumerate(kept):
        out[i, : k.size] = k
    return out, np.asarray([k.size for k in kept], np.int32)


def best_linear_loss(
    features: np.ndarray,
    mean_loss: np.ndarray,
    fit_rows: np.ndarray,
    reg: float = 1e-3,
) -> np.ndarray:
    """Expected loss of the best linear policy's arm on every instance.

    The policy is argmin_a theta_a.[1, x], with theta_a the ridge fit (float64) of
    the arms' expected losses on the instances the schedule shows: the comparator
    of "regret against the best linear policy".

    Args:
      features: [N, d] contexts.
      mean_loss: [N, K] expected losses.
      fit_rows: indices of the instances to fit on.
      reg: ridge regulariser relative to the number of fitted rows.

    Returns:
      [N] mean_loss[i, policy(x_i)].
    """
    arm = np.argmin(ridge_predict(features, mean_loss, fit_rows, reg), axis=1)
    return mean_loss[np.arange(len(features)), arm]


def view_linear_loss(
    views: np.ndarray, mean_loss: np.ndarray, fit_rows: np.ndarray
) -> np.ndarray:
    """``best_linear_loss`` of every view: [N, V], the policy fitted on view 0.

    The fit reads view 0 of the fitted instances (as with one view); each view's
    context then picks its own arm, since that is what a learner sees.
    """
    n, num_views, d = views.shape
    stacked = np.swapaxes(views, 0, 1).reshape(num_views * n, d)  # view-major rows
    loss = np.tile(mean_loss, (num_views, 1))
    return best_linear_loss(stacked, loss, fit_rows).reshape(num_views, n).T
