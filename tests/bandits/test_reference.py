"""The float64 NumPy reference, and the JAX learners' agreement with it."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import bandits, round_blocks
from mjx_bite import run as runner
from mjx_bite.bandits import reference
from mjx_bite.bandits.reference import History
from mjx_bite.envs.synthetic import make_synthetic

K = 6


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


def forced_decisions(bandit, hp, key, contexts, histories, priors, refresh=256):
    """JAX learners fed given (action, loss, prob) histories; their own decisions.

    One learner per history, vmapped with its prior (priors stacked on axis 0).
    Mirrors make_run: select with fold_in(key_agent, t), make_run's refresh and
    restore schedule (mjx_bite/round_blocks.py) for refresh_every = `refresh`.

    Returns:
      actions [H, T], probs [H, T] as numpy.
    """
    key_agent = runner.split_run_key(key)[2]
    horizon = contexts.shape[0]
    block, per_restore = round_blocks.blocks_of(bandit, horizon, refresh)

    def one(contexts, actions, losses, probs, hp, prior):
        def step(state, inp):
            t, x, a, c, p = inp
            key_select = jax.random.fold_in(key_agent, t)
            action, prob = bandit.select(key_select, state, x, hp)
            return bandit.update(state, x, a, c, p, hp), (action, prob)

        xs = (jnp.arange(horizon, dtype=jnp.int32), contexts, actions, losses, probs)
        restore = (lambda s: bandit.restore(s, hp)) if bandit.restore else None
        return round_blocks.scan_rounds(
            step, bandit.init(hp, prior), xs, horizon, block, per_restore,
            lambda s: bandit.refresh(s, hp), restore,
        )[1]  # fmt: skip

    fn = jax.jit(jax.vmap(one, in_axes=(None, 0, 0, 0, None, 0)))
    stacked = [np.stack([getattr(h, f) for h in histories]) for f in History._fields]
    actions, probs = fn(
        jnp.asarray(contexts, jnp.float32),
        jnp.asarray(stacked[0], jnp.int32),
        jnp.asarray(stacked[1], jnp.float32),
        jnp.asarray(stacked[2], jnp.float32),
        hp,
        priors,
    )
    return np.asarray(actions), np.asarray(probs)


def logged_prior(params, seed, num_rows=300):
    """Warm start from uniformly logged data of the same synthetic bandit (NumPy)."""
    pool, mean_loss = np.asarray(params.pool), np.asarray(params.mean_loss)
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, pool.shape[0], num_rows)
    arms = rng.integers(0, mean_loss.shape[1], num_rows)
    fail = rng.uniform(size=num_rows) < mean_loss[rows, arms]
    return bandits.prior_from_data(
        pool[rows],
        arms,
        fail.astype(np.float64),
        np.full(num_rows, 1.0 / mean_loss.shape[1]),
        num_arms=mean_loss.shape[1],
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
    """Synthetic bandit, the stream of key 7, and a logged prior."""
    env, params = make_synthetic(jax.random.key(dim), dim, num_arms=K, pool_size=256)
    stream = synthetic_stream(env, params, jax.random.key(7), horizon)
    return env, params, stream, logged_prior(params, seed=99)


@pytest.mark.parametrize(
    "name,options",
    [
        ("egreedy", {}),
        ("linucb", {}),
        ("linucb", {"update_form": "add"}),
        ("linucb", {"update_form": "deferred", "deferred_slots": 32}),
    ],
    ids=["egreedy", "linucb", "linucb-add", "linucb-deferred"],
)
def test_agrees_with_reference(name, options, horizon=10_000, dim=64):
    """Float32 JAX vs float64 NumPy at T = 10000, d = 64, cold and warm-started.

    Fed the reference's own history, the JAX learner makes the same decision on
    >= 99.9% of rounds (any disagreement at a near-tie); in closed loop on the
    synthetic bandit (binary losses, the same draws) cumulative losses agree within
    2%. The cold and warm learners run as one vmapped pair, the cold one with an
    all-zero Prior (A = reg * I, b = 0, as without a prior; the reference's cold
    run uses prior=None). Shorter fixed streams are checked the other way round
    (the reference fed the JAX learner's history) in tests/test_replay.py.
    """
    env, params, stream, prior = _case(dim, horizon)
    contexts, table, _, explore_u, explore_arm = stream
    key = jax.random.key(7)
    hp, hp_ref = _hyper32(name)
    refs = [
        reference.run(
            name,
            contexts,
            hp_ref,
            loss_table=table,
            prior=p,
            explore_u=explore_u,
            explore_arm=explore_arm,
        )
        for p in (None, prior)
    ]
    priors = jax.tree.map(lambda v: jnp.stack([jnp.zeros_like(v), v]), prior)
    bandit = bandits.make(name, K, dim, **options)
    refresh = min(256, bandit.max_refresh_every or 256)  # as make_run caps it
    actions, probs = forced_decisions(bandit, hp, key, contexts, refs, priors, refresh)
    for ref, act, prob in zip(refs, actions, probs, strict=True):
        agree = act == ref.actions
        assert agree.mean() >= 0.999, f"agreement {agree.mean():.5f}"
        np.testing.assert_allclose(prob[agree], ref.probs[agree], rtol=1e-6)
        for t in np.flatnonzero(~agree):  # only where float64 scores nearly tie
            gap = abs(ref.scores[t, act[t]] - ref.scores[t, ref.actions[t]])
            assert gap < 1e-3 * max(1.0, np.abs(ref.scores[t]).max()), (t, gap)

    run = runner.make_run(bandit, env, horizon, checkpoints=(horizon,), record=True)
    metrics = jax.jit(jax.vmap(run, in_axes=(None, None, None, 0)))(
        params, hp, key, priors
    )
    for i, ref in enumerate(refs):
        np.testing.assert_array_equal(
            metrics.losses[i], table[np.arange(horizon), metrics.actions[i]]
        )
        cum_jax, cum_ref = float(metrics.cum_loss[i]), ref.losses.sum()
        assert abs(cum_jax - cum_ref) <= 0.02 * cum_ref, (cum_jax, cum_ref)
