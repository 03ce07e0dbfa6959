"""LiveEnv: the closed loop, every round's chosen actions run as MJX rollouts.

A TableEnv looks the outcome of (instance, action, noise seed) up in an outcome
table simulated beforehand. A LiveEnv shows the same rounds (the same instances,
contexts and expected losses, drawn from the same keys) but executes the chosen
action as one skewering attempt inside the learners' scan, so under vmap every
round is one batch of rollouts for the whole learner batch.

Two noise modes:

- ``"table"``: the noise seed is drawn exactly as TableEnv draws it, and the
  attempt uses the table's key for (instance, seed). The rollout re-runs the one
  the table holds, so the two environments agree round by round up to
  floating-point round-off of a different batch composition.
- ``"fresh"``: each round's attempt gets a new noise key (the round's loss key),
  so no two rounds share execution noise: the closed loop with unlimited noise
  seeds. Statistics match TableEnv's within sampling error.

A rollout that produced NaN counts as a failure (loss 1); the table mode never
draws a seed whose stored rollout was invalid.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.envs import table as table_env
from mjx_bite.envs.table import TableParams, make_table_env
from mjx_bite.run import Env, Round

NOISE_MODES = ("table", "fresh")


class LiveParams(NamedTuple):
    """Arrays of a LiveEnv. N instances."""

    table: TableParams  # contexts, schedule and expected losses of the N instances
    instances: Any  # sim.randomize.Instances with leading axis N (table rows)
    noise_key: jax.Array  # [2] uint32 raw key data: the table's execution-noise root
    fresh: jax.Array  # [] bool: new noise every round instead of the table's seeds


def live_params(
    table: TableParams, instances: Any, noise_key: jax.Array, noise: str = "table"
) -> LiveParams:
    """Checks that instances and table rows line up and builds LiveParams.

    Args:
      table: TableParams of the same N instances (row i = instance i).
      instances: Instances [N].
      noise_key: typed PRNG key whose fold_in(fold_in(key, i), s) is the noise key
        of table row i, seed s (`outcomes.table_noise_key(spec)`).
      noise: "table" or "fresh" (see the module docstring). It is an array in the
        params, not a structural choice, so both modes share one compiled program.
    """
    if noise not in NOISE_MODES:
        raise ValueError(f"noise must be one of {NOISE_MODES}, got {noise!r}")
    n_table = int(table.features.shape[0])
    n_inst = int(np.shape(instances.food)[0])
    if n_table != n_inst:
        raise ValueError(f"{n_inst} instances but the table has {n_table} rows")
    data = jax.random.key_data(noise_key)
    if data.shape != (2,):
        raise ValueError(f"noise_key must be one PRNG key, got key data {data.shape}")
    return LiveParams(
        table,
        jax.tree.map(jnp.asarray, instances),
        data,
        jnp.asarray(noise == "fresh"),
    )


def make_live_env(
    attempt: Callable, dim: int, num_arms: int = 6, sampling: str = "pass"
) -> Env:
    """Env whose loss is the outcome of a skewering rollout of the chosen action.

    Args:
      attempt: skewer.make_attempt(scene, params): (key, instance, action) ->
        Outcome for one attempt; the scene must carry every shape class the
        instances use (a learner batch sees mixed foods).
      dim: context width d.
      num_arms: K (6).
      sampling: how rounds draw instances (env.make_table_env).

    Returns:
      An Env over LiveParams; observe is TableEnv's, so rounds, contexts and
      expected losses are the table's for the same keys.
    """
    table_env = make_table_env(dim, num_arms, sampling)

    def reset(key, params: LiveParams):
        return table_env.reset(key, params.table)

    def observe(key, params: LiveParams, state, t) -> Round:
        return table_env.observe(key, params.table, state, t)

    def loss(key, params: LiveParams, state, rnd: Round, action):
        del state
        inst = jax.tree.map(lambda x: x[rnd.info], params.instances)
        # table mode: the same seed draw as TableEnv.loss, then that seed's key
        valid = params.table.valid[rnd.info, action]
        seed = jax.random.categorical(key, jnp.where(valid, 0.0, -jnp.inf))
        root = jax.random.wrap_key_data(params.noise_key)
        table_key = jax.random.fold_in(jax.random.fold_in(root, rnd.info), seed)
        data = jnp.where(
            params.fresh, jax.random.key_data(key), jax.random.key_data(table_key)
        )
        outcome = attempt(jax.random.wrap_key_data(data), inst, action)
        return 1.0 - outcome.success.astype(jnp.float32)

    def context_pool(params: LiveParams):
        return table_env.context_pool(params.table)

    return Env(num_arms, dim, reset, observe, loss, context_pool)


class LiveSpec(NamedTuple):
    """Fields of the registered "live" environment: the table env's, plus noise."""

    sim: Any = None  # inputs.SimSpec
    featurizer: Any = None  # FeaturizerSpec
    phases: tuple | None = None
    show: str = "all"
    seed: int = 0
    sampling: str = "pass"
    noise: str = "table"  # "table" or "fresh" (see the module docstring)


def _table_spec(spec: LiveSpec) -> table_env.TableEnvSpec:
    return table_env.TableEnvSpec(*spec[: len(table_env.TableEnvSpec._fields)])


def _check_backend(spec: LiveSpec) -> None:
    """The live env steps the physics on the JAX backend only: on Warp the
    contact buffer is sized per call, and its batch (the learners) is not."""
    backend = "jax" if spec.sim is None else spec.sim.table.scene.backend
    if backend != "jax":
        raise ValueError(
            f"the live env runs on the JAX physics backend only; sim.backend is "
            f"{backend!r}"
        )


def validate(spec: LiveSpec, dims, num_arms: int, horizon: int) -> None:
    """The table env's checks, then the noise mode (before any simulation)."""
    table_env.validate(_table_spec(spec), dims, num_arms, horizon)
    _check_backend(spec)
    if spec.noise not in NOISE_MODES:
        raise ValueError(f"env.noise must be one of {NOISE_MODES}, got {spec.noise!r}")


def make(
    spec: LiveSpec, dim: int, *, num_arms: int = 6, cache_dir=None, **kwargs
) -> tuple[Env, LiveParams, Any]:
    """(Env, LiveParams, Prior or None): the table env's, executed live.

    The outcome table is still built (or read from the cache): the contexts,
    the expected losses behind regret and the warm-start prior come from it.
    """
    from mjx_bite import outcomes
    from mjx_bite.sim import scene as scene_lib
    from mjx_bite.sim import skewer

    if spec.noise not in NOISE_MODES:  # before the table is simulated
        raise ValueError(f"env.noise must be one of {NOISE_MODES}, got {spec.noise!r}")
    _check_backend(spec)
    sim = spec.sim
    _, table, prior = table_env.make(
        _table_spec(spec), dim, num_arms=num_arms, cache_dir=cache_dir, **kwargs
    )
    instances, food_names = outcomes.table_instances(sim.table, sim.library)
    missing = outcomes.missing_shapes(sim.table.scene, instances)
    if missing:  # one learner batch mixes foods, so one scene must carry them all
        raise ValueError(
            f"the live env needs a scene with every shape class; sim.scene carries "
            f"{sim.table.scene.shapes}, the foods also need {missing}"
        )
    scn = scene_lib.make_scene(sim.table.scene)
    # the names index the per-food force thresholds (controller iros2020)
    attempt = skewer.make_attempt(scn, sim.params, food_names=tuple(food_names))
    params = live_params(
        table, instances, outcomes.table_noise_key(sim.table), spec.noise
    )
    return make_live_env(attempt, dim, num_arms, spec.sampling), params, prior
