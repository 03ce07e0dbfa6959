"""dlinucb, degreedy, lints: float64 references, gamma = 1, LinTS's posterior, vmap."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from mjx_bite import bandits, round_blocks
from mjx_bite import run as runner
from mjx_bite.bandits import lints, reference_drift
from mjx_bite.envs.synthetic import make_synthetic
from tests.bandits.test_reference import (
    forced_decisions,
    logged_prior,
    synthetic_stream,
)

K = 6
HYPER = {
    "dlinucb": dict(alpha=0.1, reg=1.0, epsilon=0.0, gamma=0.98),
    "degreedy": dict(alpha=0.0, reg=1.0, epsilon=0.1, gamma=0.98),
    "lints": dict(alpha=0.1, reg=1.0, epsilon=0.0, gamma=1.0),
}


def _hyper32(values):
    values = {k: np.float32(v) for k, v in values.items()}
    return bandits.Hyper(**{k: jnp.asarray(v) for k, v in values.items()}), (
        bandits.Hyper(**values)
    )


def _lints_noise(key, horizon):
    """[T, K] the normals lints.select draws with make_run's keys."""
    key_agent = runner.split_run_key(key)[2]
    ts = jnp.arange(horizon, dtype=jnp.int32)
    draw = lambda t: jax.random.normal(jax.random.fold_in(key_agent, t), (K,))  # noqa: E731
    return np.asarray(jax.jit(jax.vmap(draw))(ts))


def _agreement(name, dim, horizon, hyper=None, restore_every=64, **options):
    """Teacher-forced float32 decisions vs the float64 reference, cold and warm."""
    env, params = make_synthetic(jax.random.key(dim), dim, num_arms=K, pool_size=256)
    key = jax.random.key(7)
    contexts, table, _, explore_u, explore_arm = synthetic_stream(
        env, params, key, horizon
    )
    prior = logged_prior(params, seed=99)
    hp, hp_ref = _hyper32(hyper or HYPER[name])
    noise = _lints_noise(key, horizon) if name == "lints" else None
    refs = [
        reference_drift.run(
            name,
            contexts,
            hp_ref,
            num_arms=K,
            loss_table=table,
            prior=p,
            restore_every=restore_every,
            explore_u=explore_u,
            explore_arm=explore_arm,
            noise=noise,
        )  # fmt: skip
        for p in (None, prior)
    ]
    if name != "lints":
        options["restore_every"] = restore_every
    bandit = bandits.make(name, K, dim, **options)
    priors = jax.tree.map(lambda v: jnp.stack([jnp.zeros_like(v), v]), prior)
    refresh = bandit.max_refresh_every or 256
    actions, probs = forced_decisions(bandit, hp, key, contexts, refs, priors, refresh)
    for ref, act, prob in zip(refs, actions, probs, strict=True):
        agree = act == ref.actions
        assert agree.mean() >= 0.999, f"{name}: agreement {agree.mean():.5f}"
        if name == "degreedy":
            np.testing.assert_allclose(prob[agree], ref.probs[agree], rtol=1e-6)
        for t in np.flatnonzero(~agree):  # only where float64 scores nearly tie
            gap = abs(ref.scores[t, act[t]] - ref.scores[t, ref.actions[t]])
            assert gap < 1e-3 * max(1.0, np.abs(ref.scores[t]).max()), (t, gap)


@pytest.mark.parametrize("name", sorted(reference_drift.LEARNERS))
def test_agrees_with_float64_reference_small(name):
    """The fast version: T = 1500, d = 16."""
    _agreement(name, dim=16, horizon=1500)


@pytest.mark.parametrize("form", ["set", "deferred"])
@pytest.mark.parametrize("gamma", [0.95, 0.99, 1.0])
def test_dlinucb_agrees_across_gamma(gamma, form):
    hyper = dict(HYPER["dlinucb"], gamma=gamma)
    _agreement("dlinucb", dim=16, horizon=1500, hyper=hyper, update_form=form)


@pytest.mark.parametrize("form", ["set", "deferred"])
def test_dlinucb_restore_every_round_is_the_papers_recursion(form):
    """R = 1 replenishes (1 - gamma) reg I every round: Russac et al.'s V_t."""
    _agreement("dlinucb", dim=8, horizon=300, restore_every=1, update_form=form)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name,options",
    [(n, {}) for n in sorted(reference_drift.LEARNERS)]
    + [("dlinucb", {"update_form": "deferred"})],
)
def test_agrees_with_float64_reference(name, options):
    """T = 10000, d = 64, float32 vs float64, cold and warm-started."""
    _agreement(name, dim=64, horizon=10_000, **options)


def test_reference_recursion_is_the_weighted_gram():
    """V after T rounds with R = 1 is reg I + sum gamma^(T-s) x x^T (+ the prior
    discounted like data), V~ the same with gamma^2, b likewise."""
    rng = np.random.default_rng(0)
    horizon, width, gamma, reg = 30, 4, 0.9, 0.7
    xs = rng.normal(size=(horizon, width))
    arms = rng.integers(0, 2, horizon)
    losses = rng.uniform(size=horizon)
    state = reference_drift.init(2, width, reg, None)
    for x, a, c in zip(xs, arms, losses, strict=True):
        reference_drift.update(state, x, int(a), float(c), 1.0, gamma)
        reference_drift.replenish(state, reg, gamma, 1)
    age = horizon - 1 - np.arange(horizon)
    for a in range(2):
        w = np.where(arms == a, gamma**age, 0.0)
        want = reg * np.eye(width) + np.einsum("s,si,sj->ij", w, xs, xs)
        want_sq = reg * np.eye(width) + np.einsum("s,si,sj->ij", w * w, xs, xs)
        np.testing.assert_allclose(state.gram[a], want, rtol=1e-12)
        np.testing.assert_allclose(state.gram_sq[a], want_sq, rtol=1e-12)
        np.testing.assert_allclose(state.b[a], (w * losses) @ xs, rtol=1e-12)


# ---------------------------------------------------------------- gamma = 1


@pytest.mark.parametrize(
    "name,plain,epsilon", [("dlinucb", "linucb", 0.0), ("degreedy", "egreedy", 0.3)]
)
def test_gamma_one_is_the_undiscounted_learner(name, plain, epsilon):
    """gamma = 1: the same actions as linucb / egreedy on the same streams, warm
    and cold, across refreshes."""
    dim, horizon = 8, 700
    env, params = make_synthetic(jax.random.key(3), dim, num_arms=K, pool_size=64)
    prior = logged_prior(params, seed=5)
    hp = bandits.Hyper(*(jnp.float32(v) for v in (0.2, 1.0, epsilon, 1.0)))
    keys = jax.random.split(jax.random.key(1), 4)

    def actions(algorithm, prior):
        run = runner.make_run(
            bandits.make(algorithm, K, dim), env, horizon, checkpoints=(horizon,),
            record=True, refresh_every=64,
        )  # fmt: skip
        fn = jax.jit(jax.vmap(run, in_axes=(None, None, 0, None)))
        return np.asarray(fn(params, hp, keys, prior).actions)

    for pri in (None, prior):
        np.testing.assert_array_equal(actions(name, pri), actions(plain, pri))


def test_dlinucb_deferred_form_equals_set_form():
    """After a block, the deferred form's P, M and theta (applied at restore)
    equal those the set form wrote every round; M = V^-1 V~ V^-1 of the float64
    reference; one update past R rounds without a refresh turns scores to NaN."""
    dim, rounds, reg, gamma = 5, 24, 0.7, 0.9
    rng = np.random.default_rng(4)
    xs = rng.normal(size=(rounds, dim)).astype(np.float32)
    arms = rng.integers(0, 3, rounds).astype(np.int32)
    losses = rng.uniform(size=rounds).astype(np.float32)
    hp = bandits.Hyper(*(jnp.float32(v) for v in (0.3, reg, 0.0, gamma)))
    states = {}
    for form in ("set", "deferred"):
        bandit = bandits.make("dlinucb", 3, dim, restore_every=rounds, update_form=form)
        state = bandit.init(hp)
        for x, a, c in zip(xs, arms, losses, strict=True):
            state = bandit.update(state, x, a, c, 1.0, hp)
        states[form] = (bandit, state)
    x = jnp.asarray(xs[0])
    picks = {f: int(b.select(None, st, x, hp)[0]) for f, (b, st) in states.items()}
    assert picks["set"] == picks["deferred"]
    states = {f: b.restore(st, hp) for f, (b, st) in states.items()}
    for field in ("a_inv", "cov", "theta", "b"):
        np.testing.assert_allclose(
            getattr(states["deferred"], field), getattr(states["set"], field),
            rtol=2e-5, atol=2e-6,
        )  # fmt: skip
    ref = reference_drift.init(3, dim + 1, reg, None)
    for x, a, c in zip(xs, arms, losses, strict=True):
        z = np.concatenate([[1.0], x.astype(np.float64)])
        reference_drift.update(ref, z, int(a), float(c), 1.0, gamma)
    reference_drift.replenish(ref, reg, gamma, rounds)
    v_inv = np.linalg.inv(ref.gram)
    want = v_inv @ ref.gram_sq @ v_inv
    np.testing.assert_allclose(states["deferred"].cov, want, rtol=1e-4, atol=1e-6)
    bandit = bandits.make("dlinucb", 3, dim, restore_every=2, update_form="deferred")
    state = bandit.init(hp)
    for x, a, c in zip(xs[:3], arms[:3], losses[:3], strict=True):
        state = bandit.update(state, x, a, c, 1.0, hp)  # the third is one too many
    assert np.isnan(np.asarray(bandit.restore(state, hp).cov)).any()


def test_discounting_forgets():
    """After a switch in which arm is good, gamma < 1 moves the estimate faster."""
    dim = 2
    x = jnp.asarray([0.0, 0.0], jnp.float32)
    est = {}
    for gamma in (1.0, 0.9):
        bandit = bandits.make("dlinucb", 2, dim, restore_every=8)
        hp = bandits.Hyper(0.0, 1.0, 0.0, jnp.float32(gamma))
        state = bandit.init(hp)
        for t in range(80):  # arm 0: loss 0 for 40 rounds, then 1
            state = bandit.update(state, x, 0, jnp.float32(t >= 40), 1.0, hp)
            if (t + 1) % 8 == 0:
                state = bandit.restore(state, hp)
        est[gamma] = float(bandit.theta(state)[0, 0])
    assert est[1.0] == pytest.approx(40 / 81, rel=1e-4)  # ridge on 80 rows
    # discounted ridge: sum of 0.9^(79-s) over the 40 failures / (reg + all weights)
    g = 0.9
    assert est[g] == pytest.approx((1 - g**40) / (1 - g) / (1 + (1 - g**80) / (1 - g)))
    assert est[g] > 0.85 > 0.5 > est[1.0]


# -------------------------------------------------------------- LinTS posterior


def _lints_state(dim=4, num=60, seed=0):
    rng = np.random.default_rng(seed)
    xs = rng.normal(size=(num, dim)).astype(np.float32)
    arms = rng.integers(0, K, num)
    losses = (rng.uniform(size=num) < 0.3).astype(np.float32)
    bandit = bandits.make("lints", K, dim)
    hp = bandits.Hyper(jnp.float32(0.7), jnp.float32(2.0))
    state = bandit.init(hp)
    for x, a, c in zip(xs, arms, losses, strict=True):
        state = bandit.update(state, x, int(a), c, 1.0, hp)
    z = np.concatenate([np.ones((num, 1)), xs.astype(np.float64)], axis=1)
    gram = np.stack([2.0 * np.eye(dim + 1) + z[arms == a].T @ z[arms == a]
                     for a in range(K)])  # fmt: skip
    rhs = np.stack([z[arms == a].T @ losses[arms == a] for a in range(K)])
    return (
        bandit,
        hp,
        state,
        np.linalg.inv(gram),
        np.linalg.solve(gram, rhs[..., None])[..., 0],
    )


def test_lints_posterior_is_the_ridge_posterior():
    """Mean theta = A^-1 b and covariance v^2 A^-1 equal the float64 ridge solve."""
    bandit, hp, state, cov, mean = _lints_state()
    np.testing.assert_allclose(bandit.theta(state), mean, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(state.a_inv, cov, rtol=1e-4, atol=1e-6)


def test_lints_sampled_scores_have_the_posterior_law():
    """Over 40000 keys the scores at one context have mean theta_a.x and
    covariance v^2 diag(x^T A_a^-1 x) (arms independent): checked with z-tests
    on the means and chi-square bounds on the variances, at level 1e-6."""
    bandit, hp, state, cov, mean = _lints_state()
    x = jnp.asarray([0.4, -1.0, 0.3, 0.8], jnp.float32)
    z = np.concatenate([[1.0], np.asarray(x, np.float64)])
    want_mean = mean @ z
    want_var = 0.49 * np.einsum("i,kij,j->k", z, cov, z)
    num = 40_000
    keys = jax.random.split(jax.random.key(3), num)
    draw = jax.vmap(lambda k: lints.sample_scores(k, bandit, state, x, hp)[0])
    scores = np.asarray(jax.jit(draw)(keys), np.float64)  # [N, K]
    crit = stats.norm.isf(0.5e-6)
    assert np.all(np.abs(scores.mean(0) - want_mean) < crit * np.sqrt(want_var / num))
    lo, hi = stats.chi2.interval(1 - 1e-6, num - 1)
    var = scores.var(0, ddof=1)
    assert np.all((lo * want_var / (num - 1) < var) & (var < hi * want_var / (num - 1)))
    corr = np.corrcoef(scores.T)[np.triu_indices(K, 1)]
    assert np.all(np.abs(corr) < crit / np.sqrt(num))  # independent arms


def test_lints_sample_theta_has_the_posterior_law():
    """sample_theta draws N(theta_a, v^2 A_a^-1): sample covariance of arm 0."""
    bandit, hp, state, cov, mean = _lints_state()
    keys = jax.random.split(jax.random.key(4), 20_000)
    draws = jax.jit(jax.vmap(lambda k: lints.sample_theta(k, bandit, state, hp)))(keys)
    draws = np.asarray(draws, np.float64)
    np.testing.assert_allclose(
        draws.mean(0), mean, atol=5 * np.sqrt(0.49 * cov.max() / 2e4)
    )
    emp = np.cov(draws[:, 0].T)
    np.testing.assert_allclose(emp, 0.49 * cov[0], atol=0.05 * 0.49 * cov[0].max())


def test_lints_select_probability_matches_frequencies():
    """The reported propensity of each arm equals its argmin frequency (binomial
    bounds at level 1e-6) and the probabilities over arms sum to 1."""
    bandit, hp, state, _, _ = _lints_state()
    x = jnp.asarray([0.4, -1.0, 0.3, 0.8], jnp.float32)
    num = 20_000
    keys = jax.random.split(jax.random.key(5), num)
    actions, probs = jax.jit(jax.vmap(bandit.select, in_axes=(0, None, None, None)))(
        keys, state, x, hp
    )
    actions, probs = np.asarray(actions), np.asarray(probs, np.float64)
    p = np.zeros(K)
    for a in range(K):
        if np.any(actions == a):
            p[a] = probs[actions == a][0]
            np.testing.assert_allclose(probs[actions == a], p[a], rtol=1e-6)
    _, mean, scale = lints.sample_scores(keys[0], bandit, state, x, hp)
    every = [
        float(lints.argmin_probability(mean, scale, jnp.int32(a))) for a in range(K)
    ]
    assert sum(every) == pytest.approx(1.0, abs=1e-3)
    lo, hi = stats.binom.interval(1 - 1e-6, num, np.asarray(every))
    counts = np.bincount(actions, minlength=K)
    assert np.all((lo <= counts) & (counts <= hi)), (counts, lo, hi)


def test_lints_determinism_and_scale_zero():
    bandit, hp, state, _, mean = _lints_state()
    x = jnp.asarray([0.4, -1.0, 0.3, 0.8], jnp.float32)
    key = jax.random.key(9)
    chex.assert_trees_all_equal(
        bandit.select(key, state, x, hp), bandit.select(key, state, x, hp)
    )
    keys = jax.random.split(key, 64)
    many = jax.vmap(bandit.select, in_axes=(0, None, None, None))(keys, state, x, hp)
    assert len(np.unique(many[0])) > 1
    greedy = hp._replace(alpha=jnp.float32(0.0))  # v = 0: greedy ridge
    z = np.concatenate([[1.0], np.asarray(x, np.float64)])
    a0 = jax.vmap(bandit.select, in_axes=(0, None, None, None))(keys, state, x, greedy)
    np.testing.assert_array_equal(a0[0], np.argmin(mean @ z))
    np.testing.assert_allclose(a0[1], 1.0, rtol=1e-6)


# --------------------------------------------------------------------- vmap


@pytest.mark.parametrize(
    "name,options",
    [(n, {}) for n in sorted(reference_drift.LEARNERS)]
    + [("dlinucb", {"update_form": "deferred"})],
)
def test_vmapped_runs_equal_single_runs(name, options):
    """Learner i of a vmapped run (its own alpha, reg, epsilon, gamma, key) equals
    the same learner run alone, across refreshes."""
    dim, horizon = 6, 150
    env, params = make_synthetic(jax.random.key(2), dim, num_arms=K, pool_size=32)
    if name != "lints":
        options = dict(options, restore_every=16)
    bandit = bandits.make(name, K, dim, **options)
    run = runner.make_run(bandit, env, horizon, checkpoints=(horizon,), record=True)
    hp = bandits.Hyper(
        alpha=jnp.asarray([0.0, 0.3, 1.0], jnp.float32),
        reg=jnp.asarray([0.5, 1.0, 3.0], jnp.float32),
        epsilon=jnp.asarray([0.0, 0.2, 0.5], jnp.float32),
        gamma=jnp.asarray([1.0, 0.95, 0.8], jnp.float32),
    )
    hp = bandits.broadcast_hyper(hp, 3)
    keys = jax.random.split(jax.random.key(0), 3)
    batch = jax.jit(jax.vmap(run, in_axes=(None, 0, 0, None)))(params, hp, keys, None)
    one = jax.jit(run)
    for i in range(3):
        hp_i = jax.tree.map(lambda v, i=i: v[i], hp)
        alone = one(params, hp_i, keys[i], None)
        np.testing.assert_array_equal(alone.actions, batch.actions[i])
        np.testing.assert_allclose(alone.regret, batch.regret[i], rtol=1e-6)


# ---------------------------------------------------------------- options


def test_discounted_learners_schedule_their_restores():
    """restore_every sets the runner's restores; dlinucb's buffer caps refreshes."""
    for name in ("dlinucb", "degreedy"):
        assert bandits.make(name, K, 4).restore_every == 64
        assert bandits.make(name, K, 4, restore_every=8).restore_every == 8
        with pytest.raises(ValueError, match="restore_every"):
            bandits.make(name, K, 4, restore_every=0)
    assert bandits.make("degreedy", K, 4).max_refresh_every is None
    deferred = dict(update_form="deferred")
    assert bandits.make("dlinucb", K, 4, **deferred).max_refresh_every == 64
    short = bandits.make("dlinucb", K, 4, restore_every=8, **deferred)
    assert short.max_refresh_every == 8
    small = bandits.make("dlinucb", K, 4, flush_every=16, **deferred)
    assert small.max_refresh_every == 16
    with pytest.raises(ValueError, match="flush_every"):
        bandits.make("dlinucb", K, 4, flush_every=0)
    # the runner's blocks: B-round blocks, a restore every R rounds
    learner = bandits.make("dlinucb", K, 4, restore_every=256, **deferred)
    assert round_blocks.blocks_of(learner, 1000, 256) == (64, 4)
    assert round_blocks.blocks_of(bandits.make("degreedy", K, 4), 1000, 256) == (64, 1)
    # no write-back option for degreedy: the runner's learner is the plain one
    assert (
        bandits.make_for_runner("degreedy", K, 512).options
        == bandits.make("degreedy", K, 512).options
    )
    # dlinucb: the runner's defers from DEFER_FROM_WIDTH, `make`'s never does
    assert dict(bandits.make("dlinucb", K, 512).options)["update_form"] == "set"
    wide = dict(bandits.make_for_runner("dlinucb", K, 512).options)
    narrow = dict(bandits.make_for_runner("dlinucb", K, 8).options)
    assert (wide["update_form"], narrow["update_form"]) == ("deferred", "set")
    with pytest.raises(ValueError, match="update_form"):
        bandits.make("dlinucb", K, 4, update_form="add")
    lints_wide = bandits.make_for_runner("lints", K, 512)
    assert dict(lints_wide.options)["update_form"] == "deferred"


def test_sweep_with_a_gamma_axis(tmp_path):
    """sweeps/drift_gamma.py, shrunk: gamma is a grid axis of the discounted
    learners only; summary.csv leaves it blank for the others."""
    import pandas as pd

    from mjx_bite import api, specs
    from tests.modules import REPO

    cfg = api.load_config(str(REPO / "sweeps" / "drift_gamma.py"))
    cfg.base.horizon = 40
    cfg.num_seeds = 2
    cfg.axes.alpha = (0.1,)
    cfg.axes.gamma = (0.9, 1.0)
    cfg.axes.dim = (3,)
    summary = api.execute_sweep(cfg, out_dir=tmp_path, progress=False)
    written = pd.read_csv(tmp_path / "summary.csv")
    for df in (summary, written):
        rows = {a: df[df.algorithm == a] for a in cfg.algorithms}
        assert sorted(rows["dlinucb"].gamma) == [0.9, 1.0]
        assert sorted(rows["degreedy"].gamma) == [0.9, 1.0]
        assert rows["linucb"].gamma.isna().all() and len(rows["linucb"]) == 1
        assert rows["lints"].gamma.isna().all() and rows["lints"].alpha.eq(0.1).all()
    with pytest.raises(ValueError, match="gamma"):
        cfg.axes.gamma = (0.0,)
        specs.sweep_spec(cfg)


def test_runner_restores_as_rarely_as_the_smallest_gamma_allows():
    """make_for_runner: R = the longest power of two <= 256 with gamma^R >= 1e-3;
    an explicit restore_every below that floor is rejected by name."""
    from mjx_bite.bandits import discount

    assert [discount.restore_every_for(g) for g in (0.9, 0.95, 0.98, 1.0)] == [
        64,
        128,
        256,
        256,
    ]
    for gammas, want in (((0.98, 0.95), 128), ((1.0,), 256), (None, 64)):
        learner = bandits.make_for_runner("dlinucb", K, 4, gammas=gammas)
        assert learner.restore_every == want
    with pytest.raises(ValueError, match="restore_every=256 with gamma=0.9"):
        bandits.make_for_runner("degreedy", K, 4, gammas=(0.9,), restore_every=256)
    # learners without a discount take no restore period
    assert bandits.make_for_runner("linucb", K, 4, gammas=(0.9,)).restore is None
