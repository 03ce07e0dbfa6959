"""Learners in pool coordinates: the float64 reference, the dense form, run_grid."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import bandits
from mjx_bite.bandits import pooled, reference
from mjx_bite.envs.synthetic import make_synthetic
from mjx_bite.run import Env
from mjx_bite.sweep import build_grid, choose_form, state_bytes
from tests.forms import assert_forms_agree

K, D, M, T = 6, 24, 10, 150


def _history(seed=0):
    """A fixed stream over a pool of M contexts: rows, forced actions/losses/probs."""
    rng = np.random.default_rng(seed)
    pool = rng.normal(size=(M, D)).astype(np.float32)
    rows = rng.integers(0, M, T)
    actions = rng.integers(0, K, T)
    losses = (rng.uniform(size=T) < 0.4).astype(np.float64)
    probs = rng.choice([0.25, 0.5, 1.0], T)
    prior = bandits.prior_from_data(
        rng.normal(size=(40, D)), rng.integers(0, K, 40), rng.uniform(size=40)
    )
    return pool, rows, (actions, losses, probs), prior


@pytest.mark.parametrize("warm", [False, True], ids=["cold", "warm"])
@pytest.mark.parametrize("name", ["linucb", "egreedy"])
def test_pooled_scores_match_float64_reference(name, warm):
    """Teacher-forced on one history, the pooled learner's scores at every round
    equal the float64 dense reference's (loss estimate and, for LinUCB, width)."""
    pool, rows, forced, prior = _history()
    prior = prior if warm else None
    hp = bandits.Hyper(alpha=0.7, reg=2.0, epsilon=0.1)
    ref = reference.run(
        name, pool[rows], hp, forced=forced, num_arms=K, prior=prior
    )  # [T, K] scores before each update
    bandit = pooled.make_pooled(name, K, D, M)
    state = bandit.init(hp, pooled.Pool(jnp.asarray(pool), prior))

    def step(state, inp):
        j, a, c, p = inp
        score = pooled.pool_scores(state, j, hp, name == "linucb")
        return bandit.update(state, j, a, c, p, hp), score

    xs = (jnp.asarray(rows, jnp.int32),) + tuple(
        jnp.asarray(v, jnp.float32) for v in forced
    )
    xs = (xs[0], xs[1].astype(jnp.int32), xs[2], xs[3])
    state, scores = jax.jit(lambda s: jax.lax.scan(step, s, xs))(state)
    np.testing.assert_allclose(np.asarray(scores), ref.scores, rtol=2e-4, atol=2e-4)
    assert np.asarray(state.count).sum() == T


@pytest.mark.parametrize("name", ["linucb", "egreedy"])
def test_pooled_decisions_equal_dense_ones(name):
    """The same key and history: pooled select picks what the dense learner picks,
    with the same probability (egreedy's draws come from the same key)."""
    pool, rows, forced, prior = _history(seed=1)
    hp = bandits.Hyper(alpha=0.5, reg=1.0, epsilon=0.3)
    dense = bandits.make(name, K, D)
    pool_learner = pooled.pooled_form_of(dense, M)
    keys = jax.random.split(jax.random.key(5), T)

    def step(carry, inp):
        s_dense, s_pool = carry
        key, j, a, c, p = inp
        x = jnp.asarray(pool)[j]
        got_dense = dense.select(key, s_dense, x, hp)
        got_pool = pool_learner.select(key, s_pool, j, hp)
        carry = (
            dense.update(s_dense, x, a, c, p, hp),
            pool_learner.update(s_pool, j, a, c, p, hp),
        )
        return carry, (got_dense, got_pool)

    xs = (
        keys,
        jnp.asarray(rows, jnp.int32),
        jnp.asarray(forced[0], jnp.int32),
        jnp.asarray(forced[1], jnp.float32),
        jnp.asarray(forced[2], jnp.float32),
    )
    init = (dense.init(hp, prior), pool_learner.init(hp, pooled.Pool(pool, prior)))
    _, (got_dense, got_pool) = jax.lax.scan(step, init, xs)
    np.testing.assert_array_equal(np.asarray(got_pool[0]), np.asarray(got_dense[0]))
    np.testing.assert_allclose(np.asarray(got_pool[1]), np.asarray(got_dense[1]))


@pytest.mark.parametrize("warm", [False, True], ids=["cold", "warm"])
@pytest.mark.parametrize("name", ["linucb", "egreedy"])
def test_run_grid_pooled_equals_dense(name, warm):
    """A whole grid in pool coordinates takes the same actions as the dense one,
    and "auto" picks the pooled form for a pool narrower than d'."""
    env, params = make_synthetic(jax.random.key(3), D, pool_size=M)
    axes = dict(alpha=(0.1, 1.0), reg=(1.0, 10.0), epsilon=(0.0, 0.2))
    grid = build_grid(name, axes, num_seeds=3)
    prior = _history()[3] if warm else None
    bandit = bandits.make_for_runner(name, K, D)
    assert_forms_agree(bandit, env, params, grid, T, prior)
    chosen, arg = choose_form(bandit, env, params, prior, "auto")
    assert chosen.takes_index and isinstance(arg, pooled.Pool)
    assert state_bytes(chosen) == 4 * K * (M * M + 2 * M) < state_bytes(bandit)


def test_choose_form_keeps_dense_where_pooled_does_not_pay():
    env, params = make_synthetic(jax.random.key(3), 4, pool_size=M)  # m >= d'
    bandit = bandits.make("linucb", K, 4)
    assert choose_form(bandit, env, params, None, "auto") == (bandit, None)
    refactor = bandits.make("egreedy", K, D, refactor=True)
    wide_env, wide_params = make_synthetic(jax.random.key(3), D, pool_size=M)
    assert choose_form(refactor, wide_env, wide_params, None, "auto")[0] is refactor
    no_pool = Env(K, D, env.reset, env.observe, env.loss)
    with pytest.raises(ValueError, match="context_pool"):
        choose_form(bandits.make("linucb", K, D), no_pool, params, None, "pooled")
    with pytest.raises(ValueError, match="pool_form must be one of"):
        choose_form(bandit, env, params, None, "sparse")
    with pytest.raises(ValueError, match="no pooled form"):
        choose_form(refactor, wide_env, wide_params, None, "pooled")


def test_make_pooled_rejects():
    with pytest.raises(ValueError, match="no pooled form"):
        pooled.make_pooled("thompson", K, D, M)
    with pytest.raises(ValueError, match="pool_size"):
        pooled.make_pooled("linucb", K, D, 0)
    bandit = pooled.make_pooled("linucb", K, D, M)
    with pytest.raises(ValueError, match="pool contexts"):
        bandit.init(bandits.Hyper(), pooled.Pool(jnp.zeros((M + 1, D)), None))
