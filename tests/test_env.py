"""TableEnv: schedules, outcome draws and means from a small hand-made table."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import bandits
from mjx_bite.envs.table import make_schedule, make_table_env, table_params
from mjx_bite.run import log_checkpoints, make_run, round_keys

NAMES = ("apple", "carrot", "banana_ripe")


def small_table():
    rng = np.random.default_rng(0)
    food = np.repeat(np.arange(3), 4)  # 12 instances, 4 per food
    best = np.array([0, 3, 5])[food]  # each food has one good action
    success = rng.random((12, 6, 8)) < 0.1
    success[np.arange(12), best] = rng.random((12, 8)) < 0.9
    valid = np.ones_like(success)
    valid[0, 0, :3] = False  # a few NaN rollouts
    features = np.eye(3, dtype=np.float32)[food] + 0.05 * rng.normal(size=(12, 3))
    return food, success, valid, features.astype(np.float32)


def test_schedule_phases_and_errors():
    food, *_ = small_table()
    ends, pool, size = make_schedule(
        food, NAMES, [("apple", 3), (("carrot", "apple"), 2)]
    )
    np.testing.assert_array_equal(ends, [3, 5])
    np.testing.assert_array_equal(size, [4, 8])
    assert set(pool[1, :8]) == set(range(8))
    with pytest.raises(ValueError, match="unknown food"):
        make_schedule(food, NAMES, [("durian", 3)])
    with pytest.raises(ValueError, match="no instances"):
        make_schedule(food, NAMES, [("apple", 3)], allowed=food != 0)


def test_table_params_rejects_mismatched_shapes():
    food, success, valid, features = small_table()
    sched = make_schedule(food, NAMES, [("apple", 2)])
    with pytest.raises(ValueError, match=r"features must be \[N, d\]"):
        table_params(features[:, 0], success, valid, sched)
    with pytest.raises(ValueError, match=r"success \[N, K, S\]"):
        table_params(features, success[..., 0], valid[..., 0], sched)
    with pytest.raises(ValueError, match="11 rows but success have 12 rows"):
        table_params(features[:11], success, valid, sched)
    with pytest.raises(ValueError, match="valid"):
        table_params(features, success, valid[..., :2], sched)


@pytest.mark.parametrize("sampling", ["pass", "replacement"])
def test_rounds_follow_the_schedule_and_means(sampling):
    food, success, valid, features = small_table()
    sched = make_schedule(food, NAMES, [("apple", 2), ("banana_ripe", 3)])
    params = table_params(features, success, valid, sched)
    rate = (success & valid).sum(2) / valid.sum(2)
    np.testing.assert_allclose(params.mean_loss, 1 - rate, atol=1e-6)
    env = make_table_env(3, sampling=sampling)
    state = env.reset(jax.random.key(7), params)
    shown = []
    for t in range(7):
        key_observe, _ = round_keys(jax.random.key(1), jnp.int32(t))
        shown.append(int(env.observe(key_observe, params, state, jnp.int32(t)).info))
    foods = food[shown]
    np.testing.assert_array_equal(foods, [0, 0, 2, 2, 2, 0, 0])  # cycles


def _shown(env, params, keys, horizon):
    """(instance [L, T], view [L, T]) that L runs (reset keys) are shown."""

    def run(key):
        state = env.reset(key, params)
        rounds = jax.vmap(lambda t: env.observe(jax.random.key(0), params, state, t))(
            jnp.arange(horizon, dtype=jnp.int32)
        )
        return rounds.info, rounds.index

    return jax.vmap(run)(keys)


def test_fresh_items_no_context_twice_within_a_pass():
    """Pass sampling: within a pass of a phase's pool no instance repeats; pass p
    shows each instance in a new view until all V are used; runs differ."""
    food, success, valid, features = small_table()
    rng = np.random.default_rng(3)
    views = features[:, None] + 0.01 * rng.normal(size=(12, 3, 3)).astype(np.float32)
    views[:, 0] = features
    sched = make_schedule(food, NAMES, [("apple", 12), ("carrot", 2)])
    params = table_params(features, success, valid, sched, views)
    env = make_table_env(3)
    keys = jax.random.split(jax.random.key(3), 64)
    inst, index = map(np.asarray, _shown(env, params, keys, 28))  # 2 cycles
    apple = np.concatenate([inst[:, :12], inst[:, 14:26]], axis=1)  # 24 draws
    apple_index = np.concatenate([index[:, :12], index[:, 14:26]], axis=1)
    assert set(np.unique(apple)) == {0, 1, 2, 3}
    for run in range(64):
        for p in range(6):  # passes of 4 over the 4 apple instances
            assert sorted(apple[run, 4 * p : 4 * p + 4]) == [0, 1, 2, 3]
        for p in range(2):  # 3 views: no (instance, view) twice in 3 passes
            chunk = apple_index[run, 12 * p : 12 * p + 12]
            assert len(set(chunk.tolist())) == 12
    assert len({tuple(r) for r in apple[:, :4].tolist()}) > 10  # own orders
    pool = env.context_pool(params)
    assert pool.shape == (8 * 3, 3)
    state = env.reset(keys[0], params)
    for t in range(28):
        rnd = env.observe(jax.random.key(0), params, state, jnp.int32(t))
        np.testing.assert_array_equal(pool[int(rnd.index)], rnd.context)
        view = int(rnd.index) % 3
        np.testing.assert_array_equal(rnd.context, views[int(rnd.info), view])
        np.testing.assert_allclose(
            float(rnd.linear_loss), float(params.linear_loss[rnd.info, view])
        )


def test_replacement_is_the_uniform_draw_of_one_view():
    """sampling="replacement" draws each round's slot uniformly from the round
    key, view 0, exactly as the table env always did."""
    food, success, valid, features = small_table()
    sched = make_schedule(food, NAMES, [("apple", 2), ("banana_ripe", 3)])
    params = table_params(features, success, valid, sched)
    env = make_table_env(3, sampling="replacement")
    assert env.reset(jax.random.key(0), params) == ()
    for t in range(10):
        key_observe, _ = round_keys(jax.random.key(1), jnp.int32(t))
        rnd = env.observe(key_observe, params, (), jnp.int32(t))
        phase = int(np.searchsorted(np.asarray(params.phase_end), t % 5, "right"))
        slot = jax.random.randint(
            key_observe, (), 0, params.pool_size[phase], jnp.int32
        )
        inst = int(params.pool[phase, slot])
        assert int(rnd.info) == inst
        np.testing.assert_array_equal(rnd.context, features[inst])
        assert int(rnd.index) == int(params.position[inst])
    with pytest.raises(ValueError, match="sampling"):
        make_table_env(3, sampling="bootstrap")
    with pytest.raises(ValueError, match="views"):
        table_params(features, success, valid, sched, features[:, None, :2])


def test_invalid_rollouts_are_never_drawn():
    food, success, valid, features = small_table()
    success[0, 0, :3] = True  # invalid seeds succeed; valid ones fail
    success[0, 0, 3:] = False
    params = table_params(
        features, success, valid, make_schedule(food, NAMES, [("apple", 1)])
    )
    env = make_table_env(3)
    state = env.reset(jax.random.key(1), params)
    rnd = env.observe(jax.random.key(0), params, state, jnp.int32(0))._replace(
        info=jnp.int32(0)
    )
    keys = jax.random.split(jax.random.key(2), 200)
    losses = jax.vmap(lambda k: env.loss(k, params, state, rnd, jnp.int32(0)))(keys)
    assert float(losses.min()) == 1.0


def test_linucb_learns_the_table():
    food, success, valid, features = small_table()
    sched = make_schedule(food, NAMES, [(NAMES, 1)])
    params = table_params(features, success, valid, sched)
    env = make_table_env(3)
    bandit = bandits.make("linucb", 6, 3)
    run = jax.jit(make_run(bandit, env, 300, checkpoints=log_checkpoints(300, 5)))
    m = run(params, bandits.Hyper(alpha=0.1, reg=1.0), jax.random.key(0), None)
    assert float(m.optimal_frac) > 0.7


def test_table_env_from_its_inputs():
    """The registered "table" env over stand-ins of the cached stages."""
    from types import SimpleNamespace

    from ml_collections import ConfigDict

    from mjx_bite import specs
    from mjx_bite.envs import table as table_env

    food, success, valid, features = small_table()
    table = SimpleNamespace(success=success, valid=valid, food=food, food_names=NAMES)
    order = np.arange(12)[::-1]
    ctx = SimpleNamespace(
        features=features[order],
        views=features[order][:, None],
        instance=order,
        seen=food[order] < 2,
    )
    spec = table_env.TableEnvSpec(
        featurizer=SimpleNamespace(dims=(3, 8)), show="unseen"
    )
    env, params, prior = table_env.from_inputs(spec, table, ctx, 3, "weighted")
    np.testing.assert_allclose(params.features, features)
    assert set(np.asarray(params.pool[0, : int(params.pool_size[0])])) == {8, 9, 10, 11}
    assert prior is not None and prior.xx.shape == (6, 4, 4)
    assert float(prior.xx[:, 0, 0].sum()) == pytest.approx(8 * 6)  # 8 rows, 1/p = 6
    assert table_env.from_inputs(spec, table, ctx, 3, "none")[2] is None
    published = table_env.from_inputs(spec, table, ctx, 3, "published")[2]
    assert published.theta0.shape == (6, 4)
    np.testing.assert_allclose(np.asarray(published.weight).sum(), 8)  # rows
    with pytest.raises(ValueError, match="prior form"):
        table_env.from_inputs(spec, table, ctx, 3, "flat")
    spec = spec._replace(sim=object())
    with pytest.raises(ValueError, match="not a featurizer width"):
        table_env.validate(spec, (3, 5), 6, 10)
    with pytest.raises(ValueError, match="show must be"):
        table_env.validate(spec._replace(show="some"), (3,), 6, 10)
    with pytest.raises(ValueError, match="sampling must be"):
        table_env.validate(spec._replace(sampling="bootstrap"), (3,), 6, 10)
    with pytest.raises(ValueError, match="env.sim and env.featurizer are required"):
        specs.env_spec(ConfigDict(dict(name="table")), (3,), 6, 10)


def test_regret_against_best_linear_policy():
    """The table env reports regret against the ridge-fitted linear policy too."""
    food, success, valid, features = small_table()
    params = table_params(
        features, success, valid, make_schedule(food, NAMES, [(NAMES, 1)])
    )
    # features are near one-hot per food: the best linear policy is each food's best
    mean = np.asarray(params.mean_loss)
    np.testing.assert_allclose(params.linear_loss[:, 0], mean.min(axis=1), atol=0.2)
    run = jax.jit(
        make_run(
            bandits.make("linucb", 6, 3), make_table_env(3), 200, checkpoints=(200,)
        )
    )
    m = run(params, bandits.Hyper(alpha=0.1, reg=1.0), jax.random.key(0), None)
    assert m.regret_linear.shape == (1,)
    assert float(m.regret_linear[0]) <= float(m.regret[0]) + 1e-4


def test_instances_without_a_valid_rollout_leave_the_schedule(caplog):
    food, success, valid, features = small_table()
    valid[1, 4, :] = False  # instance 1 (apple): every TA0 rollout was NaN
    sched = make_schedule(food, NAMES, [("apple", 2), ("carrot", 2)])
    with caplog.at_level("WARNING"):
        params = table_params(features, success, valid, sched)
    assert "left out" in caplog.text
    apple_pool = np.asarray(params.pool[0, : int(params.pool_size[0])])
    assert sorted(apple_pool.tolist()) == [0, 2, 3]
    assert np.all(np.isfinite(np.asarray(params.mean_loss)))
    valid[food == 0, 0, :] = False  # no apple instance is usable any more
    with pytest.raises(ValueError, match=r"phase\(s\) \[0\]"):
        table_params(features, success, valid, sched)


@pytest.mark.parametrize("sampling", ["pass", "replacement"])
def test_context_pool_rows_and_pooled_learners(sampling):
    """The pool holds the instances the schedule shows; Round.index is the row
    of the round's context in it, and a pooled grid takes the dense one's actions."""
    from mjx_bite.sweep import build_grid
    from tests.forms import assert_forms_agree

    food, success, valid, features = small_table()
    sched = make_schedule(food, NAMES, [("apple", 2), ("banana_ripe", 3)])
    params = table_params(features, success, valid, sched)
    np.testing.assert_array_equal(params.shown, [0, 1, 2, 3, 8, 9, 10, 11])
    assert (np.asarray(params.position)[4:8] == -1).all()
    env = make_table_env(3, sampling=sampling)
    pool = env.context_pool(params)
    state = env.reset(jax.random.key(4), params)
    for t in range(7):
        key_observe, _ = round_keys(jax.random.key(1), jnp.int32(t))
        rnd = env.observe(key_observe, params, state, jnp.int32(t))
        np.testing.assert_array_equal(pool[int(rnd.index)], rnd.context)
        assert int(params.shown[rnd.index]) == int(rnd.info)
    grid = build_grid("linucb", dict(alpha=(0.1, 2.0)), num_seeds=4)
    bandit = bandits.make_for_runner("linucb", 6, 3)
    assert_forms_agree(bandit, env, params, grid, 40)
