"""make_run and run_baselines: vmap consistency, metrics, common random numbers."""

import functools

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import bandits
from mjx_bite import run as runner
from mjx_bite.envs.synthetic import make_synthetic

K, D, T = 6, 4, 256  # T a multiple of refresh_every: one scan body, quicker compile
NAMES = sorted(bandits.ALGORITHMS)


@functools.cache
def _env(dim=D):
    return make_synthetic(jax.random.key(5), dim, num_arms=K, pool_size=64)


@functools.cache
def _jitted(name, vmapped=False, refresh_every=64, refactor=False):
    """jit(run) or jit(vmap(run)) over T rounds with record=True, shared by tests
    (each distinct program costs seconds of XLA compile on this CPU)."""
    env, _ = _env()
    bandit = bandits.make(name, K, D, **({"refactor": True} if refactor else {}))
    run = runner.make_run(bandit, env, T, record=True, refresh_every=refresh_every)
    return jax.jit(jax.vmap(run, in_axes=(None, 0, 0)) if vmapped else run)


def _hyper(num):
    return bandits.Hyper(
        alpha=jnp.linspace(0.0, 1.0, num, dtype=jnp.float32),
        reg=jnp.linspace(0.5, 2.0, num, dtype=jnp.float32),
        epsilon=jnp.linspace(0.0, 0.5, num, dtype=jnp.float32),
        # gamma >= 0.95: at 0.9 a 64-round restore block lets the regulariser fall
        # to 1e-3 of reg (restore_every_for's floor), where a restore's float32
        # result is as accurate but differs in the last bits between the vmapped
        # and the single program's fusions, and the decisions then part
        gamma=jnp.linspace(0.95, 1.0, num, dtype=jnp.float32),
        strength=jnp.full((num,), jnp.inf, jnp.float32),
    )


def _select(tree, i):
    return jax.tree.map(lambda v: v[i], tree)


@pytest.mark.parametrize("name", NAMES)
def test_vmapped_run_equals_single_runs(name):
    """Learner i of jit(vmap(run)) equals jit(run) with the same key and hyper
    (T = 256 in 4 refresh blocks of 64)."""
    _, params = _env()
    num = 3
    hp = _hyper(num)
    keys = jax.random.split(jax.random.key(1), num)
    batch = _jitted(name, vmapped=True)(params, hp, keys)
    for i in range(num):
        one = _jitted(name)(params, _select(hp, i), keys[i])
        np.testing.assert_array_equal(one.actions, batch.actions[i])
        chex.assert_trees_all_close(one, _select(batch, i), rtol=1e-6, atol=1e-6)


def test_metrics_are_consistent():
    _, params = _env()
    hp = bandits.Hyper(*(jnp.float32(v) for v in (0.0, 1.0, 0.2)))
    m = jax.device_get(_jitted("egreedy")(params, hp, jax.random.key(3)))
    checkpoints = np.array(runner.log_checkpoints(T))
    chex.assert_shape(
        (m.regret, m.action_counts, m.actions, m.losses, m.regret_trace),
        ((len(checkpoints),), (K,), (T,), (T,), (T,)),
    )
    np.testing.assert_allclose(m.regret, m.regret_trace[checkpoints - 1])
    np.testing.assert_array_equal(m.action_counts, np.bincount(m.actions, minlength=K))
    np.testing.assert_allclose(m.cum_loss, m.losses.sum(), rtol=1e-6)
    np.testing.assert_allclose(m.final_success, 1 - m.losses[-26:].mean(), rtol=1e-6)
    assert np.all(np.diff(m.regret_trace) >= 0) and 0 <= m.optimal_frac <= 1
    assert set(np.unique(m.losses)) <= {0.0, 1.0}
    assert m.actions.dtype == np.int32 and m.action_counts.dtype == np.int32


def _noise_env():
    """Round t's context and loss are random and do not depend on the action."""

    def observe(key, params, state, t):
        key_x, key_m = jax.random.split(key)
        return runner.Round(
            jax.random.normal(key_x, (D,)), jax.random.uniform(key_m, (K,)), None
        )

    def loss(key, params, state, rnd, action):
        return jax.random.uniform(key)

    return runner.Env(K, D, lambda key, params: (), observe, loss)


def test_common_random_numbers_determinism_and_one_trace():
    """Same seed: the same rounds for every hyperparameter; other seeds differ; a
    rerun with the same key is identical; new hyperparameter values do not retrace.
    T = 50 in blocks of 16 also covers a remainder block."""
    env = _noise_env()
    bandit = bandits.make("egreedy", K, D)
    run = runner.make_run(bandit, env, 50, record=True, refresh_every=16)
    fn = jax.jit(jax.vmap(chex.assert_max_traces(run, n=1), in_axes=(None, 0, 0)))
    hp = _hyper(4)
    keys = jnp.stack([jax.random.key(0)] * 3 + [jax.random.key(1)])
    out = fn(None, hp, keys)
    for i in (1, 2):
        np.testing.assert_array_equal(out.losses[i], out.losses[0])
    assert np.any(out.losses[3] != out.losses[0])
    assert np.any(out.actions[2] != out.actions[0])  # eps 0.33 vs 0: choices differ
    chex.assert_trees_all_equal(fn(None, hp, keys), out)
    fn(None, bandits.Hyper(*(v * 0.5 for v in hp)), keys)


def test_refresh_schedule_and_refactor():
    """LinUCB's refresh is the identity without refactor, so results do not depend
    on refresh_every; re-factorising A^-1 from A (refactor=True) changes only
    float32 rounding."""
    _, params = _env()
    hp = bandits.Hyper(*(jnp.float32(v) for v in (0.3, 0.5, 0.1)))
    key = jax.random.key(4)
    every_64 = _jitted("linucb")(params, hp, key)
    chex.assert_trees_all_equal(
        _jitted("linucb", refresh_every=7)(params, hp, key), every_64
    )
    for name in ("linucb", "egreedy", "lints"):  # those with a refactor option
        plain = _jitted(name)(params, hp, key)
        refac = _jitted(name, refactor=True)(params, hp, key)
        assert np.mean(plain.actions == refac.actions) >= 0.99


# (algorithm, alpha, epsilon, largest fraction of uniform random's regret)
SETTINGS = [
    ("linucb", 0.1, 0.0, 0.25),
    ("egreedy", 0.0, 0.0, 0.25),
    ("egreedy", 0.0, 0.05, 0.5),
    ("dlinucb", 0.1, 0.0, 0.25),
    ("degreedy", 0.0, 0.0, 0.25),
    ("lints", 0.1, 0.0, 0.25),
]
GAMMA = {"dlinucb": 0.999, "degreedy": 0.999}  # a stationary bandit: mild discount


@pytest.mark.parametrize("name", NAMES)
def test_regret_far_below_uniform(name):
    """Synthetic bandit, d = 8, T = 2048, 8 seeds: LinUCB (alpha 0.1) and greedy
    (eps 0) end below a quarter of uniform random's pseudo-regret; importance-
    weighted eps = 0.05 (exploratory weights 1/p = K / eps = 120) below half. The
    oracle has none. Settings of one algorithm share one vmapped call."""
    horizon, seeds = 2048, 8  # a multiple of refresh_every: one scan body
    env, params = _env(8)
    keys = jax.random.split(jax.random.key(2), seeds)
    checkpoints = runner.log_checkpoints(horizon)
    rows = [s for s in SETTINGS if s[0] == name]
    hp = bandits.Hyper(
        alpha=jnp.repeat(jnp.asarray([s[1] for s in rows], jnp.float32), seeds),
        reg=jnp.ones((len(rows) * seeds,), jnp.float32),
        epsilon=jnp.repeat(jnp.asarray([s[2] for s in rows], jnp.float32), seeds),
        gamma=jnp.full((len(rows) * seeds,), GAMMA.get(name, 1.0), jnp.float32),
        strength=jnp.full((len(rows) * seeds,), jnp.inf, jnp.float32),
    )
    run = runner.make_run(
        bandits.make(name, K, 8), env, horizon, checkpoints=checkpoints
    )
    learner = jax.jit(jax.vmap(run, in_axes=(None, 0, 0)))(
        params, hp, jnp.tile(keys, len(rows))
    )
    assert learner.actions is None and learner.regret_trace is None  # record=False
    base = runner.run_baselines(env, params, keys, horizon, checkpoints)
    uniform = base["uniform"]
    regret = learner.regret[:, -1].reshape(len(rows), seeds).mean(axis=1)
    for (*_, bound), r in zip(rows, regret, strict=True):
        assert r < bound * uniform.regret[:, -1].mean(), (r, uniform.regret[:, -1])
    np.testing.assert_array_equal(base["oracle"].regret, 0.0)
    np.testing.assert_array_equal(base["oracle"].optimal_frac, 1.0)
    assert learner.cum_loss.mean() < uniform.cum_loss.mean()
    assert learner.optimal_frac.mean() > 2 * uniform.optimal_frac.mean()


def test_rejects_bad_setup():
    env, _ = _env()
    with pytest.raises(ValueError, match="K=6, d=4 but the learner was made"):
        runner.make_run(bandits.make("linucb", K, D + 1), env, 10)
    with pytest.raises(ValueError, match="K=6, d=4 but the learner was made"):
        runner.make_run(bandits.make("linucb", K - 1, D), env, 10)
    with pytest.raises(ValueError, match="checkpoints must lie"):
        runner.make_run(bandits.make("linucb", K, D), env, 10, checkpoints=(0, 10))
    with pytest.raises(ValueError, match="checkpoints must lie"):
        runner.make_run(bandits.make("linucb", K, D), env, 10, checkpoints=(11,))
    with pytest.raises(ValueError, match="horizon must be >= 1"):
        runner.make_run(bandits.make("linucb", K, D), env, 0)
    with pytest.raises(ValueError, match="dim, num_arms and pool_size"):
        make_synthetic(jax.random.key(0), 0)


def test_log_checkpoints():
    cps = runner.log_checkpoints(1000, num=20)
    assert cps[0] == 1 and cps[-1] == 1000 and list(cps) == sorted(set(cps))
    assert runner.log_checkpoints(1) == (1,)


def test_deferred_linucb_caps_the_refresh_block():
    """LinUCB with deferred updates (8 buffer slots) under refresh_every = 64: the
    runner refreshes every 8 rounds, so the learner, vmapped over 3 settings,
    makes the same choices as the gather-and-set form over T = 256 rounds; with
    the cap removed, the buffer would overflow and drop corrections."""
    env, params = _env()
    hp = _hyper(3)
    keys = jax.random.split(jax.random.key(2), 3)
    out = {}
    for form in ("set", "deferred"):
        bandit = bandits.make("linucb", K, D, update_form=form, deferred_slots=8)
        run = runner.make_run(bandit, env, T, record=True, refresh_every=64)
        out[form] = jax.jit(jax.vmap(run, in_axes=(None, 0, 0)))(params, hp, keys)
    np.testing.assert_array_equal(out["deferred"].actions, out["set"].actions)
    np.testing.assert_allclose(out["deferred"].regret, out["set"].regret, rtol=1e-5)
