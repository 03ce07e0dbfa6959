"""The float64 NumPy reference, and the JAX learners' agreement with it."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import bandits
from mjx_bite import run as runner
from mjx_bite.bandits import reference
from mjx_bite.synthetic import make_synthetic

K = 6


def synthetic(key, dim, **kwargs):
    # make_synthetic adds [P, K] + [K] (synthetic.py:53); allow that rank promotion.
    with jax.numpy_rank_promotion("allow"):
        return make_synthetic(key, dim, **kwargs)


HYPER = {
    "linucb": dict(alpha=0.1, reg=1.0, epsilon=0.0),
    "egreedy": dict(alpha=0.0, reg=1.0, epsilon=0.1),
}


def _hyper32(name):
    """The same hyperparameters as float32 arrays (JAX) and float32 scalars (NumPy)."""
    values = {k: np.float32(v) for k, v in HYPER[name].items()}
    return bandits.Hyper(**{k: jnp.asarray(v) for k, v in values.items()}), (
        bandits.Hyper(**values)
    )


def synthetic_stream(env, params, key, horizon):
    """What make_run's keys give the learner: rounds, loss table, egreedy's draws.

    Returns numpy (contexts [T, d], loss_table [T, K], mean_loss [T, K],
    explore_u [T], explore_arm [T]), following run.split_run_key / round_keys and
    egreedy.select's use of its key.
    """
    key_reset, key_rounds, key_agent = runner.split_run_key(key)
    env_state = env.reset(key_reset, params)

    def one(t):
        key_observe, key_loss = runner.round_keys(key_rounds, t)
        rnd = env.observe(key_observe, params, env_state, t)
        arms = jnp.arange(env.num_arms, dtype=jnp.int32)
        table = jax.vmap(lambda a: env.loss(key_loss, params, env_state, rnd, a))(arms)
        key_explore, key_arm = jax.random.split(jax.random.fold_in(key_agent, t))
        u = jax.random.uniform(key_explore)
        arm = jax.random.randint(key_arm, (), 0, env.num_arms, jnp.int32)
        return rnd.context, table, rnd.mean_loss, u, arm

    out = jax.jit(jax.vmap(one))(jnp.arange(horizon, dtype=jnp.int32))
    return tuple(np.asarray(v) for v in out)


def forced_decisions(bandit, hp, key, contexts, history, prior=None, refresh=256):
    """JAX learner fed a given (action, loss, prob) history; its own decisions [T].

    Mirrors make_run: select with fold_in(key_agent, t), refresh every `refresh`.
    """
    key_agent = runner.split_run_key(key)[2]
    horizon = contexts.shape[0]

    num_blocks, tail = divmod(horizon, refresh)

    @jax.jit
    def fn(contexts, actions, losses, probs, hp, prior):
        def step(state, inp):
            t, x, a, c, p = inp
            key_select = jax.random.fold_in(key_agent, t)
            action, prob = bandit.select(key_select, state, x, hp)
            return bandit.update(state, x, a, c, p, hp), (action, prob)

        def block(state, inp):
            state, out = jax.lax.scan(step, state, inp)
            return bandit.refresh(state, hp), out

        ts = jnp.arange(horizon, dtype=jnp.int32)
        xs = (ts, contexts, actions, losses, probs)
        head = jax.tree.map(
            lambda v: v[: num_blocks * refresh].reshape(
                num_blocks, refresh, *v.shape[1:]
            ),
            xs,
        )
        state, out = jax.lax.scan(block, bandit.init(hp, prior), head)
        out = jax.tree.map(lambda v: v.reshape(num_blocks * refresh), out)
        if tail:
            rest = jax.tree.map(lambda v: v[num_blocks * refresh :], xs)
            out = jax.tree.map(
                lambda a, b: jnp.concatenate([a, b]),
                out,
                jax.lax.scan(step, state, rest)[1],
            )
        return out

    actions, probs = fn(
        jnp.asarray(contexts, jnp.float32),
        jnp.asarray(history.actions, jnp.int32),
        jnp.asarray(history.losses, jnp.float32),
        jnp.asarray(history.probs, jnp.float32),
        hp,
        prior,
    )
    return np.asarray(actions), np.asarray(probs)


def logged_prior(env, params, key, num_rows=300):
    """Warm start from uniformly logged data of the same synthetic bandit."""
    key_rows, key_arms, key_fail = jax.random.split(key, 3)
    rows = jax.random.randint(key_rows, (num_rows,), 0, params.pool.shape[0])
    arms = jax.random.randint(key_arms, (num_rows,), 0, env.num_arms)
    fail = jax.random.uniform(key_fail, (num_rows,)) < params.mean_loss[rows, arms]
    return bandits.prior_from_data(
        np.asarray(params.pool[rows]),
        np.asarray(arms),
        np.asarray(fail, np.float64),
        np.full(num_rows, 1.0 / env.num_arms),
        num_arms=env.num_arms,
    )


# ---------------------------------------------------------------- the reference


def test_reference_matches_direct_solve():
    """Sherman-Morrison in float64 equals solving the weighted ridge system."""
    rng = np.random.default_rng(0)
    dim, num = 5, 40
    xs = rng.normal(size=(num, dim))
    actions = rng.integers(0, 3, num)
    losses = rng.uniform(size=num)
    probs = rng.uniform(0.2, 1.0, num)
    prior = bandits.Prior(
        xx=np.stack([np.eye(dim + 1) * (k + 1) for k in range(3)]),
        xc=rng.normal(size=(3, dim + 1)),
    )
    hp = bandits.Hyper(alpha=0.3, reg=0.7, epsilon=0.2)
    for weighted in (False, True):
        state = reference.init(3, dim, hp, prior)
        gram = np.asarray(prior.xx) + 0.7 * np.eye(dim + 1)
        rhs = np.array(prior.xc)
        for x, a, c, p in zip(xs, actions, losses, probs, strict=True):
            w = 1.0 / p if weighted else 1.0
            z = reference.augment(x, True)
            reference.update(state, z, int(a), c, w)
            gram[a] += w * np.outer(z, z)
            rhs[a] += w * c * z
        np.testing.assert_allclose(state.a_inv, np.linalg.inv(gram), atol=1e-10)
        np.testing.assert_allclose(
            state.theta, np.linalg.solve(gram, rhs[..., None])[..., 0], atol=1e-10
        )
        np.testing.assert_array_equal(state.count, np.bincount(actions, minlength=3))


def test_reference_forced_on_own_history_reproduces_it():
    rng = np.random.default_rng(1)
    contexts = rng.normal(size=(200, 4))
    table = (rng.uniform(size=(200, K)) < 0.5).astype(float)
    hp = bandits.Hyper(alpha=0.2, reg=1.0, epsilon=0.3)
    draws = dict(explore_u=rng.uniform(size=200), explore_arm=rng.integers(0, K, 200))
    for name in ("linucb", "egreedy"):
        own = reference.run(name, contexts, hp, loss_table=table, **draws)
        np.testing.assert_array_equal(own.losses, table[np.arange(200), own.actions])
        again = reference.run(name, contexts, hp, num_arms=K, forced=own[:3], **draws)
        np.testing.assert_array_equal(again.actions, own.actions)
        np.testing.assert_array_equal(again.scores, own.scores)


def test_reference_decisions():
    hp = bandits.Hyper(alpha=1.0, reg=1.0, epsilon=0.6)
    assert reference.decide("linucb", np.array([0.0, -1.0, -1.0]), hp) == (1, 1.0)
    # egreedy: exploration to the greedy arm has probability 1 - eps + eps / K.
    assert reference.decide("egreedy", np.zeros(3), hp, 0.1, 0) == (
        0,
        pytest.approx(0.6),
    )
    assert reference.decide("egreedy", np.zeros(3), hp, 0.1, 2) == (
        2,
        pytest.approx(0.2),
    )
    assert reference.decide("egreedy", np.zeros(3), hp, 0.7, 2) == (
        0,
        pytest.approx(0.6),
    )


def test_reference_rejects_bad_input():
    hp = bandits.Hyper()
    table = np.zeros((3, K))
    with pytest.raises(ValueError, match="unknown algorithm"):
        reference.run("ucb", np.zeros((3, 2)), hp, loss_table=table)
    with pytest.raises(ValueError, match=r"contexts must be \[T, d\]"):
        reference.run("linucb", np.zeros(3), hp, loss_table=table)
    with pytest.raises(ValueError, match="dim"):
        reference.run("linucb", np.zeros((3, 0)), hp, loss_table=table)
    with pytest.raises(ValueError, match="loss_table"):
        reference.run("linucb", np.zeros((4, 2)), hp, loss_table=table)
    with pytest.raises(ValueError, match="exactly one"):
        reference.run("linucb", np.zeros((3, 2)), hp)
    with pytest.raises(ValueError, match="num_arms is required"):
        reference.run("linucb", np.zeros((3, 2)), hp, forced=(np.zeros(3, int),) * 3)
    with pytest.raises(ValueError, match="reg must be > 0"):
        reference.init(K, 2, bandits.Hyper(reg=0.0))
    with pytest.raises(ValueError, match="prior has shapes"):
        reference.init(K, 2, hp, bandits.Prior(np.zeros((K, 2, 2)), np.zeros((K, 2))))


# ------------------------------------------------- float32 JAX vs float64 NumPy


@functools.cache
def _case(dim, horizon):
    """Synthetic bandit, the stream of key 7, and a logged prior (shared by cases)."""
    env, params = synthetic(jax.random.key(dim), dim, num_arms=K, pool_size=256)
    stream = synthetic_stream(env, params, jax.random.key(7), horizon)
    return env, params, stream, logged_prior(env, params, jax.random.key(99))


@pytest.mark.parametrize("name", sorted(bandits.ALGORITHMS))
@pytest.mark.parametrize("warm", [False, True], ids=["cold", "prior"])
@pytest.mark.parametrize("horizon,dim", [(1000, 8), (10_000, 64)])
def test_agrees_with_reference(name, warm, horizon, dim):
    """Teacher-forced decisions agree on >= 99.9% of rounds; closed-loop cumulative
    losses agree within 2% (binary losses on the synthetic bandit)."""
    env, params, (contexts, table, _, explore_u, explore_arm), prior = _case(
        dim, horizon
    )
    prior = prior if warm else None
    key = jax.random.key(7)
    hp, hp_ref = _hyper32(name)
    ref = reference.run(
        name,
        contexts,
        hp_ref,
        loss_table=table,
        prior=prior,
        explore_u=explore_u,
        explore_arm=explore_arm,
    )
    bandit = bandits.make(name, K, dim)

    actions, probs = forced_decisions(bandit, hp, key, contexts, ref, prior)
    agree = actions == ref.actions
    assert agree.mean() >= 0.999, f"agreement {agree.mean():.5f}"
    np.testing.assert_allclose(probs[agree], ref.probs[agree], rtol=1e-6)
    # Disagreements only where the float64 scores of the two arms nearly tie.
    for t in np.flatnonzero(~agree):
        gap = abs(ref.scores[t, actions[t]] - ref.scores[t, ref.actions[t]])
        assert gap < 1e-3 * max(1.0, np.abs(ref.scores[t]).max()), (t, gap)

    run = jax.jit(
        runner.make_run(bandit, env, horizon, checkpoints=(horizon,), record=True)
    )
    metrics = run(params, hp, key, prior)
    np.testing.assert_array_equal(
        np.asarray(metrics.losses), table[np.arange(horizon), metrics.actions]
    )
    cum_jax, cum_ref = float(metrics.cum_loss), ref.losses.sum()
    assert abs(cum_jax - cum_ref) <= 0.02 * cum_ref, (cum_jax, cum_ref)
