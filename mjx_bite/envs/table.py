"""The table environment: rounds over a simulated outcome table and its contexts.

These sit above the bandit core: they may know about outcome tables and contexts,
the core only sees the Env functions and a params pytree.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite import bandits
from mjx_bite.bandits.base import Prior
from mjx_bite.envs.schedule import (  # noqa: F401 - part of this env's API
    _drop_undefined,
    best_linear_loss,
    make_schedule,
    usable_instances,
    view_linear_loss,
)
from mjx_bite.imputation import impute_arrays
from mjx_bite.inputs import check_dims
from mjx_bite.run import Env, Round, check_rows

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
    success, valid = np.asarray(success, bool), np.asarray(valid, bool)
    check_rows(("features", features), ("success", success), "NKS")
    if success.shape != valid.shape:
        raise ValueError(f"success {success.shape} and valid {valid.shape} differ")
    views = features[:, None] if views is None else np.asarray(views, np.float32)
    if views.ndim != 3 or views.shape[::2] != features.shape:
        raise ValueError(
            f"views must be [N, V, d] for features [N, d]; got {views.shape} and "
            f"{features.shape}"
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


def warm_start_prior(
    key: jax.Array,
    params: TableParams,
    seen: np.ndarray,
    rows_per_instance: int = 1,
    *,
    form: str = "weighted",
    food: np.ndarray | None = None,
) -> Prior | None:
    """Ridge statistics of uniformly logged attempts on seen-food instances.

    Each seen instance gets `rows_per_instance` attempts with a uniform action and
    the simulated outcome of a uniformly drawn valid noise seed (p = 1/K). The
    same logged rows make every form (bandits.prior_from_data): "weighted" sums
    them weighted 1/p; "marginal" sums the same on the bias feature alone;
    "published" is the original code's warm start from their doubly robust loss
    vectors (per-food direct method from these rows, as the published simulator
    imputed them); "none" is no prior.

    Args:
      key: typed PRNG key.
      params: the table env's params.
      seen: [N] bool instances of previously seen foods.
      rows_per_instance: logged attempts per seen instance.
      form: one of bandits.PRIOR_FORMS.
      food: [N] int food index of every instance ("published" only: the DR
        vectors are imputed per food).

    Returns:
      Prior for the learners (bias feature included), or None for "none".
    """
    if form not in bandits.PRIOR_FORMS:
        raise ValueError(
            f"prior form must be one of {bandits.PRIOR_FORMS}, got {form!r}"
        )
    if form == "none":
        return None
    if form == "published" and food is None:
        raise ValueError("the published prior needs each instance's food index")
    seen = np.asarray(seen, bool)
    if seen.shape != (params.features.shape[0],) or not seen.any():
        raise ValueError(
            f"seen must be [N={params.features.shape[0]}] bool with some True"
        )
    usable = seen & usable_instances(params.valid)
    inst = np.repeat(np.flatnonzero(usable), int(rows_per_instance)).astype(np.int32)
    num_arms = params.success.shape[1]

    def one(key, i):
        key_action, key_seed = jax.random.split(key)
        action = jax.random.randint(key_action, (), 0, num_arms, jnp.int32)
        valid = params.valid[i, action]
        s = jax.random.categorical(key_seed, jnp.where(valid, 0.0, -jnp.inf))
        return action, 1.0 - params.success[i, action, s].astype(jnp.float32)

    keys = jax.random.split(key, inst.size)
    action, loss = jax.device_get(jax.jit(jax.vmap(one))(keys, jnp.asarray(inst)))
    propensity = np.full(inst.size, 1.0 / num_arms)
    vectors = None
    if form == "published":
        _, food_id = np.unique(np.asarray(food)[inst], return_inverse=True)
        _, dr = impute_arrays(
            jnp.asarray(food_id, jnp.int32),
            jnp.asarray(action, jnp.int32),
            jnp.asarray(loss, jnp.float32),
            jnp.asarray(propensity, jnp.float32),
            int(food_id.max()) + 1,
            num_arms,
        )
        vectors = np.asarray(dr, np.float64)
    return bandits.prior_from_data(
        np.asarray(params.features)[inst],
        np.asarray(action),
        np.asarray(loss),
        propensity,
        num_arms=num_arms,
        form=form,
        loss_vectors=vectors,
    )


class TableEnvSpec(NamedTuple):
    """Fields of the registered "table" environment."""

    sim: Any = None  # inputs.SimSpec of the outcome table (configs/sim.py)
    featurizer: Any = None  # FeaturizerSpec of the contexts (configs/featurizer.py)
    # [(food or foods, rounds), ...]; None: one phase over every food
    phases: tuple | None = None
    show: str = "all"  # instances the schedule may show: "all" or "unseen"
    seed: int = 0  # key of the warm start's logged attempts
    sampling: str = "pass"  # "pass" (fresh items) or "replacement" (make_table_env)


SHOW = ("all", "unseen")


def validate(spec: TableEnvSpec, dims, num_arms: int, horizon: int) -> None:
    """ValueError naming a bad field of the table environment."""
    del horizon  # phases repeat cyclically
    if spec.sim is None or spec.featurizer is None:
        raise ValueError("env.sim and env.featurizer are required by the table env")
    if num_arms != 6:
        raise ValueError(f"the outcome table has 6 actions, got num_arms={num_arms}")
    check_dims(dims, spec.featurizer.dims, "axes.dim")
    if spec.show not in SHOW:
        raise ValueError(f"show must be 'all' or 'unseen', got {spec.show!r}")
    if spec.sampling not in SAMPLINGS:
        raise ValueError(f"sampling must be one of {SAMPLINGS}, got {spec.sampling!r}")


def make(
    spec: TableEnvSpec,
    dim: int,
    *,
    num_arms: int = 6,
    cache_dir=None,
    prior_form: str = "none",
    **unused,
) -> tuple[Env, TableParams, Any]:
    """(Env, TableParams, Prior or None): the cached outcome table and contexts.

    Unless prior_form is "none", the prior holds one uniformly logged attempt per
    seen-food instance, keyed by spec.seed, in that form (warm_start_prior).
    """
    del unused  # horizon: phases repeat cyclically
    from mjx_bite import inputs

    validate(spec, (dim,), num_arms, 0)
    table = inputs.load_or_simulate(spec.sim, cache_dir)
    ctx = inputs.context_table(spec.featurizer, table, dim, cache_dir)
    return from_inputs(spec, table, ctx, dim, prior_form)


def from_inputs(
    spec: TableEnvSpec, table, ctx, dim: int, prior_form: str = "none"
) -> tuple[Env, TableParams, Any]:
    """The table env of an OutcomeTable and a ContextTable (rows in any order)."""
    order = np.argsort(np.asarray(ctx.instance))
    features = np.asarray(ctx.features, np.float32)[order]
    views = np.asarray(ctx.views, np.float32)[order]
    seen = np.asarray(ctx.seen, bool)[order]
    phases = spec.phases or ((tuple(table.food_names), 1),)
    allowed = ~seen if spec.show == "unseen" else None
    schedule = make_schedule(table.food, table.food_names, phases, allowed)
    params = table_params(features, table.success, table.valid, schedule, views)
    prior = None
    if prior_form != "none" and seen.any():
        key = jax.random.key(int(spec.seed))
        prior = warm_start_prior(
            key, params, seen, form=prior_form, food=np.asarray(table.food)
        )
    return make_table_env(dim, 6, spec.sampling), params, prior
