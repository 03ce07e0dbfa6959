"""LiveEnv: rollouts inside the learners' scan reproduce the outcome table.

Tiny but real physics: 6 instances (two ellipsoid foods x three backgrounds), an
outcome table of 2 noise seeds, then 12 uniform learners x 6 rounds run in
closed loop (72 rollouts in one compiled program, both noise modes).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from configs import foods as foods_config
from mjx_bite import bandits, outcomes, sim
from mjx_bite.envs.live import LiveSpec, live_params, make, make_live_env
from mjx_bite.envs.table import make_schedule, make_table_env, table_params
from mjx_bite.run import make_run, round_keys, split_run_key
from mjx_bite.sim import scene as scene_lib
from mjx_bite.sim import skewer

FOODS = ("banana_ripe", "grape")  # one shape class: the cheapest scene
LEARNERS, ROUNDS, SEEDS = 12, 6, 2


@pytest.fixture(scope="module")
def world():
    """(attempt, TableParams, Instances, noise root, outcome table)."""
    library = sim.make_library(foods_config.FOODS)
    table_np = sim.food_table({f: library[f] for f in FOODS})
    f_idx, b_idx = sim.grid_indices(len(FOODS), 3, 1)
    instances = jax.device_get(
        sim.sample_instances(jax.random.key(3), table_np, f_idx, b_idx)
    )
    scn = sim.make_scene(sim.SceneSpec(mode="fork", shapes=(0,)))
    attempt = skewer.make_attempt(
        scn, skewer.SimParams(backgrounds=scene_lib.background_arrays())
    )
    root = jax.random.key(11)
    runner = outcomes.make_runner(attempt)
    table = outcomes.simulate(root, runner, instances, table_np.names, SEEDS, 72)
    features = np.eye(len(FOODS), dtype=np.float32)[table.food]
    sched = make_schedule(table.food, table_np.names, [(FOODS, 1)])
    params = table_params(features, table.success, table.valid, sched)
    return attempt, params, instances, root, table


@pytest.fixture(scope="module")
def runs(world):
    """Per-round losses [L, T] of TableEnv and LiveEnv in both noise modes."""
    attempt, params, instances, root, _ = world
    bandit = bandits.make("egreedy", 6, len(FOODS))
    hp = bandits.Hyper(epsilon=1.0)  # uniform: actions do not depend on losses
    keys = jax.random.split(jax.random.key(5), LEARNERS)

    def batch(env, env_params):
        run = make_run(bandit, env, ROUNDS, checkpoints=(ROUNDS,), record=True)
        return jax.jit(jax.vmap(run, in_axes=(None, None, 0, None)))(
            env_params, hp, keys, None
        )

    table_m = batch(make_table_env(len(FOODS)), params)
    live_env = make_live_env(attempt, len(FOODS))
    live_run = jax.jit(
        jax.vmap(
            make_run(bandit, live_env, ROUNDS, checkpoints=(ROUNDS,), record=True),
            in_axes=(None, None, 0, None),
        )
    )
    out = {"lookup": table_m}
    for noise in ("table", "fresh"):  # one compiled program for both modes
        lp = live_params(params, instances, root, noise)
        out[noise] = live_run(lp, hp, keys, None)
    return jax.device_get(out)


def test_table_noise_reruns_the_tables_rollouts(runs):
    """Same instances, same seeds, same keys: the same outcome in (nearly) every
    round; a flip may only come from round-off of another batch composition."""
    lookup, live = runs["lookup"], runs["table"]
    np.testing.assert_array_equal(lookup.actions, live.actions)
    agree = np.mean(lookup.losses == live.losses)
    assert agree >= 0.95, f"only {agree:.2f} of rounds agree"
    assert 0.0 < lookup.losses.mean() < 1.0  # the comparison is not trivial


def test_fresh_noise_matches_within_sampling_error(world, runs):
    """New noise each round: the mean loss equals the table's expected loss of the
    (instance, action) pairs played, within the sampling error of both."""
    _, params, *_ = world
    lookup, fresh = runs["lookup"], runs["fresh"]
    np.testing.assert_array_equal(lookup.actions, fresh.actions)
    inst = shown_instances(params, jax.random.split(jax.random.key(5), LEARNERS))
    mean = np.asarray(params.mean_loss)  # [N, K] from SEEDS rollouts per cell
    cell = inst * 6 + fresh.actions  # [L, T]
    p = mean.ravel()[cell]
    n = p.size
    counts = np.bincount(cell.ravel(), minlength=mean.size)
    # the variance from smoothed cell rates: with SEEDS = 2 rollouts a cell often
    # reads 0 or 1, and its plug-in variance 0 would claim no sampling error
    smooth = (mean.ravel() * SEEDS + 0.5) / (SEEDS + 1.0)
    var = (
        np.sum(smooth[cell] * (1 - smooth[cell]))
        + np.sum(counts**2 * smooth * (1 - smooth)) / SEEDS
    ) / n**2
    diff = float(fresh.losses.mean() - p.mean())
    assert abs(diff) <= 4 * np.sqrt(var) + 1e-6, (diff, np.sqrt(var))


def shown_instances(params, keys):
    """[L, T] instance of each round, from the env keys alone (as make_run does)."""
    env = make_table_env(len(FOODS))

    def one(key):
        key_reset, key_rounds, _ = split_run_key(key)
        state = env.reset(key_reset, params)
        ts = jnp.arange(ROUNDS, dtype=jnp.int32)
        return jax.vmap(
            lambda t: env.observe(round_keys(key_rounds, t)[0], params, state, t).info
        )(ts)

    return np.asarray(jax.vmap(one)(keys))


def test_bad_noise_mode_and_row_mismatch(world):
    _, params, instances, root, _ = world
    with pytest.raises(ValueError, match="noise must be one of"):
        live_params(params, instances, root, "sometimes")
    short = jax.tree.map(lambda x: x[:3], instances)
    with pytest.raises(ValueError, match="3 instances but the table has 6 rows"):
        live_params(params, short, root)


def test_builder_rejects_bad_noise_before_simulating(tmp_path):
    with pytest.raises(ValueError, match="env.noise must be one of"):
        make(LiveSpec(noise="later"), 8, cache_dir=tmp_path)


def test_builder_gives_the_attempt_the_tables_food_names(tmp_path, monkeypatch):
    """The iros2020 controller's per-food thresholds need the food names: the
    live env passes the table's (no table is simulated here)."""
    from mjx_bite import specs
    from mjx_bite.envs import table as table_env
    from mjx_bite.sim import scene as scene_lib
    from mjx_bite.sim import skewer
    from tests.modules import REPO, load_module

    cfg = load_module(REPO / "configs/sim.py", "sim_config_live").get_config()
    cfg.controller = "iros2020"
    sim = specs.sim_spec(cfg)
    seen = {}

    class StopError(Exception):
        pass

    def attempt(scn, params, **kwargs):
        seen.update(kwargs)
        raise StopError

    monkeypatch.setattr(table_env, "make", lambda *a, **k: (None, None, None))
    monkeypatch.setattr(scene_lib, "make_scene", lambda spec: None)
    monkeypatch.setattr(skewer, "make_attempt", attempt)
    with pytest.raises(StopError):
        make(LiveSpec(sim=sim), 8, cache_dir=tmp_path)
    assert seen["food_names"] == tuple(sim.table.foods)
