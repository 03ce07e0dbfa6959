"""Bandit environments over a simulated outcome table or a logged dataset.

These sit above the bandit core: they may know about outcome tables and contexts,
the core only sees the Env functions and a params pytree.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.imputation import impute_dm, impute_dr
from mjx_bite.linear_fit import ridge_predict
from mjx_bite.logged import LoggedData, check_logged
from mjx_bite.run import Env, Round

IMPUTATIONS = ("dr", "dm")
log = logging.getLogger(__name__)


SAMPLINGS = ("pass", "replacement")


class TableParams(NamedTuple):
    """Arrays of a TableEnv. N instances, V views, S noise seeds, P phases."""

    features: jax.Array  # [N, d] float32 context of each instance (its view 0)
    success: jax.Array  # [N, K, S] bool simulated outcome per action and noise seed
    valid: jax.Array  # [N, K, S] bool (False: that rollout produced NaN)
    mean_loss: jax.Array  # [N, K] float32 1 - success rate over valid seeds
    phase_end: jax.Array  # [P] int32 first round after each phase
    pool: jax.Array  # [P, M] int32 instance indices of each phase (padded)
    pool_size: jax.Array  # [P] int32 valid entries of each row of pool
    linear_loss: jax.Array  # [N, V] float32 expected loss of the best linear arm
    shown: jax.Array  # [m] int32 the instances some phase shows, ascending
    position: jax.Array  # [N] int32 row of each instance in `shown` (-1: never shown)
    views: jax.Array  # [N, V, d] float32 every view's context; views[:, 0] = features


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
    views: np.ndarray | None = None,
) -> TableParams:
    """Validates shapes and builds TableParams (means over valid seeds).

    An instance with an action whose every rollout produced NaN has no defined
    expected loss for that action: it is left out of the schedule's pools (with
    a warning), and a phase left with no instance is an error.

    Args:
      features: [N, d] context of each instance (view 0).
      success, valid: [N, K, S] bool outcome table.
      schedule: make_schedule's (phase_end, pool, pool_size).
      views: [N, V, d] contexts of every rendered view (views[:, 0] must equal
        features); None: one view.
    """
    features = np.asarray(features, np.float32)
    views = features[:, None] if views is None else np.asarray(views, np.float32)
    if views.ndim != 3 or views.shape[::2] != features.shape:
        raise ValueError(
            f"views must be [N, V, d] for features [N, d]; got {views.shape} and "
            f"{features.shape}"
        )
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
    defined = valid.any(axis=2)  # [N, K] at least one valid rollout
    rate = np.where(defined, (success & valid).sum(2) / np.maximum(valid.sum(2), 1), 0)
    phase_end, pool, pool_size = schedule
    pool, pool_size = _drop_undefined(pool, pool_size, usable_instances(valid))
    shown = np.unique(np.concatenate([p[:n] for p, n in zip(pool, pool_size)]))
    linear = view_linear_loss(views, 1.0 - rate, shown)
    position = np.full(features.shape[0], -1, np.int32)
    position[shown] = np.arange(shown.size, dtype=np.int32)
    return TableParams(
        jnp.asarray(features),
        jnp.asarray(success),
        jnp.asarray(valid),
        jnp.asarray(1.0 - rate, jnp.float32),
        jnp.asarray(phase_end),
        jnp.asarray(pool),
        jnp.asarray(pool_size),
        jnp.asarray(linear, jnp.float32),
        jnp.asarray(shown, jnp.int32),
        jnp.asarray(position),
        jnp.asarray(views),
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


def pass_slot(key: jax.Array, n: jax.Array, size: jax.Array, width: int) -> tuple:
    """Slot of the n-th draw from a pool of `size` shown once per pass.

    Pass p = n // size is a permutation of the pool's slots drawn from
    ``fold_in(key, p)`` (sorting uniform draws; padding slots sort last), so
    within a pass no slot repeats and every pass is drawn anew. Stateless: the
    round counter and the run's key fix it, so chunking and vmap change nothing.
    A round sorts `width` numbers (M of the pool, a few hundred).

    Args:
      key: this phase's key of the run.
      n: [] int32 rounds this phase has shown before this one.
      size: [] int32 valid slots of the pool.
      width: M, the pool's padded width (static).

    Returns:
      (slot [] int32 in [0, size), pass [] int32).
    """
    pass_index = n // size
    u = jax.random.uniform(jax.random.fold_in(key, pass_index), (width,))
    u = jnp.where(jnp.arange(width) < size, u, jnp.inf)
    return jnp.argsort(u)[n % size].astype(jnp.int32), pass_index


def make_table_env(dim: int, num_arms: int = 6, sampling: str = "pass") -> Env:
    """Each round: an instance of the current phase's pool, one view's context,
    and the binary outcome of the chosen action under a drawn noise seed.

    Phases repeat cyclically when the horizon outlasts the schedule.

    Args:
      dim: context width d.
      num_arms: K.
      sampling: "pass" (the robot's problem: every attempt is a new item; each
        learner sees the phase's instances in its own random order, each at most
        once per pass, and pass p shows an instance in the p-th view of its own
        random order of views, so a context repeats only after V passes) or
        "replacement" (each round draws an instance uniformly, view 0; the
        learner may meet the same context many times).
    """
    if sampling not in SAMPLINGS:
        raise ValueError(f"sampling must be one of {SAMPLINGS}, got {sampling!r}")

    def reset(key, params):
        del params
        return key if sampling == "pass" else ()

    def pick_replacement(key, params: TableParams, t):
        cycle = t % params.phase_end[-1]
        phase = jnp.searchsorted(params.phase_end, cycle, side="right")
        slot = jax.random.randint(key, (), 0, params.pool_size[phase], jnp.int32)
        return params.pool[phase, slot], jnp.zeros((), jnp.int32)

    def pick_pass(run_key, params: TableParams, t):
        total = params.phase_end[-1]
        cycle = t % total
        phase = jnp.searchsorted(params.phase_end, cycle, side="right")
        start = jnp.where(phase > 0, params.phase_end[jnp.maximum(phase - 1, 0)], 0)
        # rounds of this phase in earlier cycles of the schedule, then this cycle's
        n = (t // total) * (params.phase_end[phase] - start) + (cycle - start)
        key_phase = jax.random.fold_in(run_key, phase)
        slot, pass_index = pass_slot(
            jax.random.fold_in(key_phase, 0),
            n,
            params.pool_size[phase],
            params.pool.shape[1],
        )
        inst = params.pool[phase, slot]
        num_views = params.views.shape[1]
        order = jax.random.permutation(
            jax.random.fold_in(jax.random.fold_in(key_phase, 1), inst), num_views
        )
        return inst, order[pass_index % num_views].astype(jnp.int32)

    def observe(key, params: TableParams, state, t):
        if sampling == "pass":
            inst, view = pick_pass(state, params, t)
        else:
            inst, view = pick_replacement(key, params, t)
        num_views = params.views.shape[1]
        return Round(
            params.views[inst, view],
            params.mean_loss[inst],
            inst,
            params.linear_loss[inst, view],
            params.position[inst] * num_views + view,
        )

    def loss(key, params: TableParams, state, rnd: Round, action):
        del state
        valid = params.valid[rnd.info, action]
        seed = jax.random.categorical(key, jnp.where(valid, 0.0, -jnp.inf))
        return 1.0 - params.success[rnd.info, action, seed].astype(jnp.float32)

    def context_pool(params: TableParams):
        # rows (shown instance, view), view fastest: Round.index above
        views = np.asarray(params.views)[np.asarray(params.shown)]
        return views.reshape(-1, views.shape[-1])

    return Env(num_arms, dim, reset, observe, loss, context_pool)


class LoggedParams(NamedTuple):
    """Arrays of a LoggedEnv. n logged rows, K arms, d context width."""

    features: jax.Array  # [n, d] float32 context of each row
    imputed: jax.Array  # [n, K] float32 imputed full loss vector of each row
    food: jax.Array  # [n] int32 food index of each row (index into sorted names)


def logged_params(
    data: LoggedData, imputation: str = "dr", num_arms: int = 6
) -> LoggedParams:
    """Imputes a full loss vector per logged row, as the published simulator did.

    Args:
      data: a logged dataset of n rows (validated with `check_logged`).
      imputation: "dr" (doubly robust, the published simulator) or "dm" (per-food
        direct method).
      num_arms: K.

    Returns:
      LoggedParams; mean_loss and the realised loss of a round are both the imputed
      vector, so pseudo-regret is measured against the imputed best action.
    """
    if imputation not in IMPUTATIONS:
        raise ValueError(f"imputation must be one of {IMPUTATIONS}, got {imputation!r}")
    data = check_logged(data, num_arms=num_arms)
    impute = impute_dr if imputation == "dr" else impute_dm
    vectors = impute(data, num_arms=num_arms)
    _, food_id = np.unique(data.food, return_inverse=True)
    return LoggedParams(
        jnp.asarray(data.x, jnp.float32),
        jnp.asarray(vectors, jnp.float32),
        jnp.asarray(food_id, jnp.int32),
    )


def make_logged_env(dim: int, num_arms: int = 6, horizon: int | None = None) -> Env:
    """Replays logged rows without replacement: one permutation per run.

    reset draws a permutation of the n rows from its key; round t shows row perm[t],
    its context and imputed loss vector; the loss of the chosen action is its
    imputed entry (deterministic given the row).

    Args:
      dim: context width d (must equal the data's).
      num_arms: K.
      horizon: the run's T; when given, reset checks T <= n while tracing (a clear
        ValueError before compile). Without it rows repeat cyclically after n rounds.

    Returns:
      An Env whose state is the permutation [n] int32.
    """

    def reset(key, params: LoggedParams):
        n, d = params.features.shape
        k = params.imputed.shape[1]
        if d != dim or k != num_arms:
            raise ValueError(
                f"logged data has d={d}, K={k} but the env was made with "
                f"d={dim}, K={num_arms}"
            )
        if horizon is not None and horizon > n:
            raise ValueError(
                f"horizon {horizon} exceeds the {n} logged rows (rows are drawn "
                "without replacement)"
            )
        return jax.random.permutation(key, n).astype(jnp.int32)

    def observe(key, params: LoggedParams, perm, t):
        del key
        row = perm[t % perm.shape[0]]
        return Round(params.features[row], params.imputed[row], row, index=row)

    def loss(key, params: LoggedParams, perm, rnd: Round, action):
        del key, perm
        return params.imputed[rnd.info, action]

    def context_pool(params: LoggedParams):
        return np.asarray(params.features)

    return Env(num_arms, dim, reset, observe, loss, context_pool)


def build_logged(
    env_cfg: Any, dim: int, num_arms: int, cache_dir, horizon: int | None = None
) -> tuple[Env, LoggedParams, None]:
    """ENV_BUILDERS entry "logged": env_cfg.path (.csv/.npz), env_cfg.imputation.

    env_cfg may also carry `horizon` (checked against the number of rows).
    """
    del cache_dir
    from mjx_bite.logged import load_logged

    path = os.path.expanduser(str(env_cfg.path))
    data = load_logged(path, num_arms=num_arms)
    params = logged_params(data, str(env_cfg.get("imputation", "dr")), num_arms)
    horizon = horizon if horizon is not None else env_cfg.get("horizon", None)
    n = int(params.features.shape[0])
    if horizon is not None and int(horizon) > n:
        raise ValueError(
            f"{path}: horizon {int(horizon)} exceeds the {n} logged rows (rows are "
            "drawn without replacement)"
        )
    if int(params.features.shape[1]) != dim:
        raise ValueError(
            f"{path}: logged contexts have d={int(params.features.shape[1])}, "
            f"but dim={dim} was asked for"
        )
    env = make_logged_env(dim, num_arms, None if horizon is None else int(horizon))
    return env, params, None


def build_table(
    env_cfg: Any, dim: int, num_arms: int, cache_dir
) -> tuple[Env, TableParams, Any]:
    """ENV_BUILDERS entry "table": simulated outcome table + contexts of width d.

    env_cfg fields: sim (configs/sim.py), featurizer (configs/featurizer.py),
    optional phases [(food or foods, rounds), ...] (default: one phase over every
    food), optional show ("all" or "unseen": instances the schedule may show,
    default "all"), optional warm_start (default True: a prior from one uniformly
    logged attempt per seen-food instance, seed env_cfg.get("seed", 0)).

    Returns:
      (Env, TableParams, Prior or None).
    """
    from mjx_bite.commands import protocol as command
    from mjx_bite.protocol import warm_start_prior

    if num_arms != 6:
        raise ValueError(f"the outcome table has 6 actions, got num_arms={num_arms}")
    dims = tuple(int(d) for d in env_cfg.featurizer.dims)
    if dim not in dims:
        raise ValueError(f"dim={dim} is not a featurizer width; featurizer.dims={dims}")
    show = str(env_cfg.get("show", "all"))
    if show not in ("all", "unseen"):
        raise ValueError(f"show must be 'all' or 'unseen', got {show!r}")
    table = command.outcome_table(env_cfg, cache_dir, {})
    ctx = command.context_table(env_cfg, table, dim, cache_dir, {})
    order = np.argsort(np.asarray(ctx.instance))
    sampling = str(env_cfg.get("sampling", "pass"))
    if sampling not in SAMPLINGS:
        raise ValueError(f"sampling must be one of {SAMPLINGS}, got {sampling!r}")
    features = np.asarray(ctx.features, np.float32)[order]
    views = np.asarray(ctx.views, np.float32)[order]
    seen = np.asarray(ctx.seen, bool)[order]
    phases = env_cfg.get("phases", None) or ((tuple(table.food_names), 1),)
    allowed = ~seen if show == "unseen" else None
    schedule = make_schedule(table.food, table.food_names, phases, allowed)
    params = table_params(features, table.success, table.valid, schedule, views)
    prior = None
    if bool(env_cfg.get("warm_start", True)) and seen.any():
        key = jax.random.key(int(env_cfg.get("seed", 0)))
        prior = warm_start_prior(key, params, seen)
    return make_table_env(dim, num_arms, sampling), params, prior
