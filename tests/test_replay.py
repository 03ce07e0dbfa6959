"""replay(): full-information streams, scalar vs array arguments, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import bandits, replay
from mjx_bite import run as runner
from mjx_bite.bandits import reference, reference_drift

T, D, K = 60, 3, 4
NAMES = sorted(bandits.ALGORITHMS)


def _stream(seed=0, horizon=T):  # one T everywhere: replay programs are shared
    """Contexts [T, D] and binary losses [T, K] with a linear signal."""
    rng = np.random.default_rng(seed)
    contexts = rng.normal(size=(horizon, D)).astype(np.float32)
    weights = rng.normal(size=(D, K))
    fail = rng.uniform(size=(horizon, K)) < 1 / (1 + np.exp(-2 * contexts @ weights))
    return contexts, fail.astype(np.float32)


def test_result_shapes_and_definitions():
    contexts, losses = _stream()
    res = replay("linucb", contexts, losses, alpha=0.1)
    assert [a.shape for a in res] == [(T,)] * 3
    assert res.actions.dtype == np.int32 and res.losses.dtype == np.float32
    np.testing.assert_array_equal(res.losses, losses[np.arange(T), res.actions])
    np.testing.assert_allclose(
        res.regret, np.cumsum(res.losses - losses.min(axis=1)), rtol=1e-6
    )


@pytest.mark.parametrize("name", NAMES)
def test_array_arguments_equal_scalar_runs(name):
    """Learner i of a zipped [L] batch equals replay with the i-th scalars."""
    contexts, losses = _stream(1)
    alpha, reg = np.array([0.0, 0.5]), np.array([1.0, 3.0])
    epsilon, seed = np.array([0.0, 0.4]), np.array([3, 4])
    batch = replay(
        name, contexts, losses, alpha=alpha, reg=reg, epsilon=epsilon, seed=seed
    )
    assert [a.shape for a in batch] == [(2, T)] * 3
    for i in range(2):
        one = replay(
            name,
            contexts,
            losses,
            alpha=float(alpha[i]),
            reg=float(reg[i]),
            epsilon=float(epsilon[i]),
            seed=int(seed[i]),
        )
        np.testing.assert_array_equal(one.actions, batch.actions[i])
        np.testing.assert_array_equal(one.losses, batch.losses[i])
        np.testing.assert_allclose(one.regret, batch.regret[i], rtol=1e-6)


def test_zipped_broadcast_determinism_and_keys():
    """Arrays zip (not a product) and scalars broadcast; the same seed gives the
    same actions, different seeds different actions when epsilon > 0."""
    contexts, losses = _stream(2)
    res = replay("egreedy", contexts, losses, epsilon=0.5, seed=np.array([0, 1]))
    assert res.actions.shape == (2, T)
    assert np.any(res.actions[0] != res.actions[1])
    again = [replay("egreedy", contexts, losses, epsilon=0.5, seed=0) for _ in "ab"]
    np.testing.assert_array_equal(again[0].actions, res.actions[0])
    np.testing.assert_array_equal(again[1].actions, res.actions[0])


def test_shuffle_permutes_rows_per_seed():
    contexts, _ = _stream()
    rows = np.repeat(np.arange(T, dtype=np.float32)[:, None], K, axis=1)  # loss = row
    ordered = replay("linucb", contexts, rows, seed=np.array([0, 1]))
    np.testing.assert_array_equal(ordered.losses, np.tile(np.arange(T), (2, 1)))
    mixed = replay("linucb", contexts, rows, seed=np.array([0, 1]), shuffle=True)
    for order in mixed.losses:
        np.testing.assert_array_equal(np.sort(order), np.arange(T))
    assert np.any(mixed.losses[0] != mixed.losses[1])
    assert np.any(mixed.losses[0] != np.arange(T))


@pytest.mark.parametrize("name", NAMES)
def test_prior_and_reference_agreement(name):
    """A warm start moves the first decisions; the float64 reference fed replay's
    own history makes the same decisions."""
    contexts, losses = _stream(3)
    # Logged data in which arm 2 always succeeds and the others always fail.
    logged_x = np.tile(np.eye(D, dtype=np.float32), (8, 1))
    arms = np.arange(logged_x.shape[0]) % K
    prior = bandits.prior_from_data(
        logged_x, arms, (arms != 2).astype(np.float32), num_arms=K
    )
    hp = dict(alpha=0.1, reg=1.0, epsilon=0.0, gamma=0.9 if name[0] == "d" else 1.0)
    cold = replay(name, contexts, losses, **hp)
    warm = replay(name, contexts, losses, prior=prior, **hp)
    assert warm.actions[0] == 2
    assert cold.actions[0] == 0 or name == "lints"  # lints draws its first pick
    for res, pri in ((cold, None), (warm, prior)):
        forced = (res.actions, res.losses, np.ones(T))  # eps = 0: prob 1
        if name in reference_drift.LEARNERS:
            key_agent = runner.split_run_key(jax.random.key(0))[2]  # seed 0
            noise = [jax.random.normal(jax.random.fold_in(key_agent, t), (K,))
                     for t in range(T)]  # fmt: skip
            ref = reference_drift.run(
                name, contexts, bandits.Hyper(**hp), forced=forced, num_arms=K,
                prior=pri, noise=np.asarray(noise),
            )  # fmt: skip
        else:
            ref = reference.run(
                name, contexts, bandits.Hyper(**hp), forced=forced, num_arms=K,
                prior=pri,
            )  # fmt: skip
        assert np.mean(ref.actions == res.actions) >= 0.999


def test_gamma_is_zipped_and_one_is_the_plain_learner():
    """gamma broadcasts with the other arrays; at gamma = 1 dlinucb / degreedy
    replay the actions of linucb / egreedy, and gamma < 1 changes them."""
    contexts, losses = _stream(5)
    for name, plain, eps in (("dlinucb", "linucb", 0.0), ("degreedy", "egreedy", 0.3)):
        batch = replay(name, contexts, losses, alpha=0.2, epsilon=eps,
                       gamma=np.array([1.0, 0.7]), seed=1)  # fmt: skip
        base = replay(plain, contexts, losses, alpha=0.2, epsilon=eps, seed=1)
        np.testing.assert_array_equal(batch.actions[0], base.actions)
        assert np.any(batch.actions[1] != base.actions)


def test_real_valued_losses():
    contexts, losses = _stream(4)
    real = losses * 3.0 - 1.5
    res = replay("linucb", contexts, real, alpha=0.0, reg=np.array([1.0, 2.0]))
    np.testing.assert_array_equal(res.losses[0], real[np.arange(T), res.actions[0]])


@pytest.mark.parametrize(
    "contexts,losses,match",
    [
        (np.zeros((T, D)), np.zeros((T + 1, K)), "rows"),
        (np.zeros(T), np.zeros((T, K)), r"contexts must be \[T, d\]"),
        (np.zeros((T, D)), np.zeros(T), r"losses \[T, K\]"),
        (np.zeros((T, D, 1)), np.zeros((T, K)), r"\[T, d\]"),
        (np.zeros((0, D)), np.zeros((0, K)), "empty"),
        (np.zeros((T, 0)), np.zeros((T, K)), "empty"),
        (np.zeros((T, D)), np.zeros((T, 0)), "empty"),
        (np.full((T, D), np.nan), np.zeros((T, K)), "finite"),
        (np.zeros((T, D)), np.full((T, K), np.inf), "finite"),
    ],
)
def test_rejects_bad_streams(contexts, losses, match):
    with pytest.raises(ValueError, match=match):
        replay("linucb", contexts, losses)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(alpha=-1.0), "alpha"),
        (dict(alpha=np.array([0.1, -0.1])), "alpha"),
        (dict(reg=0.0), "reg"),
        (dict(reg=-2.0), "reg"),
        (dict(epsilon=1.01), "epsilon"),
        (dict(epsilon=-0.5), "epsilon"),
        (dict(gamma=0.0), r"gamma must be in \(0, 1\]"),
        (dict(gamma=np.array([0.9, 1.5])), "gamma"),
        (dict(seed=0.5), "seed"),
        (dict(alpha=np.ones((2, 2))), "1-D"),
        (dict(alpha=np.ones(2), seed=np.arange(3)), "broadcast"),
        (dict(prior=bandits.Prior(jnp.zeros((K, D, D)), jnp.zeros((K, D)))), "prior"),
    ],
)
def test_rejects_bad_arguments(kwargs, match):
    contexts, losses = _stream()
    with pytest.raises(ValueError, match=match):
        replay("linucb", contexts, losses, **kwargs)


def test_rejects_unknown_algorithm():
    contexts, losses = _stream()
    with pytest.raises(ValueError, match="unknown algorithm"):
        replay("thompson", contexts, losses)
