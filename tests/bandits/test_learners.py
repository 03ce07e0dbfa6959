"""Every registered learner: shapes, known answers, exploration, vmap, bad input."""

import functools
import inspect

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from mjx_bite import bandits
from mjx_bite.bandits import reference

K, D = 4, 3
NAMES = sorted(bandits.ALGORITHMS)


def _hyper(alpha=0.5, reg=2.0, epsilon=0.2, gamma=1.0):
    return bandits.Hyper(*(jnp.float32(v) for v in (alpha, reg, epsilon, gamma)))


def _history(num=12, dim=D, seed=0):
    rng = np.random.default_rng(seed)
    xs = rng.normal(size=(num, dim)).astype(np.float32)
    actions = rng.integers(0, K, num).astype(np.int32)
    losses = rng.integers(0, 2, num).astype(np.float32)
    probs = rng.uniform(0.25, 1.0, num).astype(np.float32)
    return xs, actions, losses, probs


def _prior(dim=D, seed=1):
    xs, actions, losses, probs = _history(40, dim, seed)
    return bandits.prior_from_data(xs, actions, losses, probs, num_arms=K)


def _feed(bandit, hp, history, prior=None):
    state = bandit.init(hp, prior)
    for x, a, c, p in zip(*history, strict=True):
        state = bandit.update(state, x, a, c, p, hp)
    return state


# ------------------------------------------------------------- shapes, dtypes


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("warm", [False, True], ids=["cold", "prior"])
def test_shapes_and_dtypes(name, warm, jit, key):
    bandit = bandits.make(name, num_arms=K, dim=D)
    hp = _hyper()
    prior = _prior() if warm else None
    state = jit(bandit.init)(hp, prior)
    chex.assert_shape(state.a_inv, (K, D + 1, D + 1))
    chex.assert_shape(state.b, (K, D + 1))
    chex.assert_shape(state.count, (K,))
    assert state.a_inv.dtype == state.b.dtype == jnp.float32
    assert state.count.dtype == jnp.int32
    assert getattr(state, "gram", None) is None  # refactor=False stores no Gram
    chex.assert_shape(bandit.theta(state), (K, D + 1))

    x = jnp.asarray([0.3, -1.0, 2.0], jnp.float32)
    action, prob = jit(bandit.select)(key, state, x, hp)
    chex.assert_shape((action, prob), ((), ()))
    assert action.dtype == jnp.int32 and prob.dtype == jnp.float32
    assert 0 <= int(action) < K and 0.0 < float(prob) <= 1.0

    new = jit(bandit.update)(state, x, action, jnp.float32(1.0), prob, hp)
    chex.assert_trees_all_equal_shapes_and_dtypes(new, state)
    chex.assert_tree_all_finite(new)
    np.testing.assert_array_equal(new.count, np.eye(K, dtype=np.int32)[int(action)])
    chex.assert_trees_all_equal_shapes_and_dtypes(jit(bandit.refresh)(new, hp), new)


@pytest.mark.parametrize("name", NAMES)
def test_options_change_widths(name):
    hp = _hyper()
    factory = bandits.ALGORITHMS[name][0]
    if "refactor" in inspect.signature(factory).parameters:
        state = bandits.make(name, K, D, bias=False, refactor=True).init(hp)
        chex.assert_shape(
            (state.a_inv, state.b, state.gram), ((K, D, D), (K, D), (K, D, D))
        )
    else:  # the discounted learners: W^-1 and B (dlinucb: also M)
        state = bandits.make(name, K, D, bias=False).init(hp)
        chex.assert_shape((state.a_inv, state.b), ((K, D, D), (K, D)))
        if name == "dlinucb":
            chex.assert_shape(state.cov, (K, D, D))
    with pytest.raises(ValueError, match="prior has shapes"):  # prior includes bias
        bandits.make(name, K, D, bias=False).init(hp, _prior())


def test_registry():
    assert set(NAMES) == {"linucb", "egreedy", "dlinucb", "degreedy", "lints"}
    assert bandits.uses("linucb") == ("alpha", "reg", "strength")
    assert bandits.uses("egreedy") == ("reg", "epsilon", "strength")
    assert bandits.uses("dlinucb") == ("alpha", "reg", "gamma", "strength")
    assert bandits.uses("degreedy") == ("reg", "epsilon", "gamma", "strength")
    assert bandits.uses("lints") == ("alpha", "reg", "strength")
    for name in NAMES:
        b = bandits.make(name, 5, 7)
        assert (b.name, b.num_arms, b.dim) == (name, 5, 7)


# ---------------------------------------------------------- known answers


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("warm", [False, True], ids=["cold", "prior"])
def test_statistics_match_reference(name, warm):
    """A^-1, b and theta after a weighted history equal the float64 reference."""
    hp = _hyper()
    history = _history()
    prior = _prior() if warm else None
    state = _feed(bandits.make(name, K, D), hp, history, prior)
    ref = reference.init(K, D, bandits.Hyper(*(float(v) for v in hp)), prior)
    # importance weighted by default; LinUCB, LinTS and D-LinUCB weight 1 (at the
    # default gamma = 1 the discounted learners hold the undiscounted statistics)
    weighted = name in ("egreedy", "degreedy")
    for x, a, c, p in zip(*history, strict=True):
        z = reference.augment(x, True)
        reference.update(ref, z, int(a), float(c), 1.0 / float(p) if weighted else 1.0)
    np.testing.assert_allclose(state.a_inv, ref.a_inv, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(state.b, ref.b, rtol=1e-5, atol=1e-5)
    theta = bandits.make(name, K, D).theta(state)
    np.testing.assert_allclose(theta, ref.theta, rtol=1e-4, atol=1e-5)


def test_unweighted_egreedy_ignores_prob():
    hp = _hyper()
    xs, actions, losses, probs = _history()
    bandit = bandits.make("egreedy", K, D, importance_weighted=False)
    state = _feed(bandit, hp, (xs, actions, losses, probs))
    ones = _feed(bandit, hp, (xs, actions, losses, np.ones_like(probs)))
    chex.assert_trees_all_close(state, ones)


def test_linucb_scores_known_answer():
    """One pull of arm 0 at x: width shrinks there, so the next pick is arm 1."""
    bandit = bandits.make("linucb", K, D)
    hp = _hyper(alpha=1.0, reg=1.0)
    x = jnp.asarray([1.0, 0.0, 0.0], jnp.float32)
    state = bandit.init(hp)
    assert int(bandit.select(None, state, x, hp)[0]) == 0  # all tie: lowest index
    state = bandit.update(state, x, jnp.int32(0), jnp.float32(0.0), 1.0, hp)
    # A_0 = I + z z^T with z = (1, 1, 0, 0): x^T A_0^-1 x = 2 - 4/3 = 2/3.
    z = np.array([1.0, 1.0, 0.0, 0.0])
    np.testing.assert_allclose(
        state.a_inv[0], np.linalg.inv(np.eye(4) + np.outer(z, z)), atol=1e-6
    )
    assert int(bandit.select(None, state, x, hp)[0]) == 1


def _decisions(bandit, hp, history, key, prior=None):
    """Decision of each round when fed the given history, and the argmin theta.x."""

    @jax.jit
    def fn(history, hp):
        def step(state, inp):
            t, x, a, c, p = inp
            action, prob = bandit.select(jax.random.fold_in(key, t), state, x, hp)
            z = bandits.augment(x, True)
            greedy = jnp.argmin(bandit.theta(state) @ z).astype(jnp.int32)
            return bandit.update(state, x, a, c, p, hp), (action, prob, greedy)

        ts = jnp.arange(history[0].shape[0], dtype=jnp.int32)
        return jax.lax.scan(step, bandit.init(hp, prior), (ts, *history))[1]

    return fn(tuple(jnp.asarray(v) for v in history), hp)


def test_epsilon_zero_is_greedy_and_alpha_zero_is_greedy_ridge(key):
    """egreedy(eps=0) picks argmin theta.x with prob 1; so does LinUCB(alpha=0).

    Fed with p = 1 (what either learner reports at eps = 0), so both fit the same
    unweighted ridge regression.
    """
    xs, actions, losses, probs = _history(300, seed=3)
    history = (xs, actions, losses, np.ones_like(probs))
    hp = _hyper(alpha=0.0, epsilon=0.0)
    eg, prob, greedy = _decisions(bandits.make("egreedy", K, D), hp, history, key)
    np.testing.assert_array_equal(eg, greedy)
    np.testing.assert_array_equal(prob, 1.0)
    lin, lin_prob, _ = _decisions(bandits.make("linucb", K, D), hp, history, key)
    np.testing.assert_array_equal(lin, eg)
    np.testing.assert_array_equal(lin_prob, 1.0)


# ------------------------------------------------------------- exploration


def _explore_counts(epsilon, num=20_000):
    """Arm counts of egreedy's select over `num` keys from a fixed, learnt state."""
    bandit = bandits.make("egreedy", K, D)
    hp = _hyper(epsilon=epsilon)
    state = _feed(bandit, hp, _history(30, seed=4))
    x = jnp.asarray([0.5, -0.2, 1.0], jnp.float32)
    greedy = int(jnp.argmin(state.theta @ bandits.augment(x, True)))
    keys = jax.random.split(jax.random.key(11), num)
    actions, probs = jax.jit(jax.vmap(bandit.select, in_axes=(0, None, None, None)))(
        keys, state, x, hp
    )
    return (
        greedy,
        np.bincount(np.asarray(actions), minlength=K),
        np.asarray(actions),
        probs,
    )


@pytest.mark.parametrize("epsilon", [0.3, 1.0])
def test_exploration_frequencies_are_binomial(epsilon):
    """Each other arm is drawn with probability eps / K, the greedy one 1 - eps + eps/K;
    counts lie inside two-sided binomial bounds at level 1e-6 per arm."""
    num = 20_000
    greedy, counts, actions, probs = _explore_counts(epsilon, num)
    p = np.full(K, epsilon / K)
    p[greedy] += 1.0 - epsilon
    lo, hi = stats.binom.interval(1.0 - 1e-6, num, p)
    assert np.all((lo <= counts) & (counts <= hi)), (counts, lo, hi)
    np.testing.assert_allclose(probs, p[actions], rtol=1e-6)


def test_select_is_deterministic_per_key(key):
    bandit = bandits.make("egreedy", K, D)
    hp = _hyper(epsilon=0.5)
    state = _feed(bandit, hp, _history())
    x = jnp.ones((D,), jnp.float32)
    first = bandit.select(key, state, x, hp)
    chex.assert_trees_all_equal(first, bandit.select(key, state, x, hp))
    keys = jax.random.split(key, 64)
    actions = jax.vmap(bandit.select, in_axes=(0, None, None, None))(
        keys, state, x, hp
    )[0]
    assert len(np.unique(actions)) > 1
    linucb = bandits.make("linucb", K, D)
    lstate = linucb.init(hp)
    lin = jax.vmap(linucb.select, in_axes=(0, None, None, None))(keys, lstate, x, hp)[0]
    assert len(np.unique(lin)) == 1  # LinUCB does not use its key


# -------------------------------------------------------------------- vmap


@pytest.mark.parametrize("name", NAMES)
def test_vmapped_units_equal_single_learners(name, key):
    """select/update of learner i in a vmapped batch equal the unbatched calls."""
    bandit = bandits.make(name, K, D)
    num = 3
    hp = bandits.Hyper(
        alpha=jnp.asarray([0.0, 0.5, 2.0], jnp.float32),
        reg=jnp.asarray([0.5, 1.0, 4.0], jnp.float32),
        epsilon=jnp.asarray([0.0, 0.3, 1.0], jnp.float32),
        gamma=jnp.asarray([1.0, 0.9, 0.97], jnp.float32),
        strength=jnp.full((num,), jnp.inf, jnp.float32),
    )
    keys = jax.random.split(key, num)
    x = jnp.asarray([0.2, 1.0, -0.7], jnp.float32)
    hist = _history(5)
    states = jax.vmap(lambda h: _feed(bandit, h, hist))(hp)
    actions, probs = jax.vmap(bandit.select, in_axes=(0, 0, None, 0))(
        keys, states, x, hp
    )
    loss = jnp.float32(1.0)
    new = jax.jit(jax.vmap(bandit.update, in_axes=(0, None, 0, None, 0, 0)))(
        states, x, actions, loss, probs, hp
    )
    for i in range(num):
        hp_i = jax.tree.map(lambda v, i=i: v[i], hp)
        state_i = _feed(bandit, hp_i, hist)
        chex.assert_trees_all_close(state_i, jax.tree.map(lambda v, i=i: v[i], states))
        a_i, p_i = bandit.select(keys[i], state_i, x, hp_i)
        assert (int(a_i), float(p_i)) == (int(actions[i]), float(probs[i]))
        new_i = bandit.update(state_i, x, a_i, loss, p_i, hp_i)
        chex.assert_trees_all_close(new_i, jax.tree.map(lambda v, i=i: v[i], new))


def test_linucb_update_forms_agree():
    """'add' and 'deferred' hold the same learner as 'set' (gather-and-set).

    'add' writes the same inverses; 'deferred' leaves them stale until refresh,
    but its scores and theta already equal set's, and after refresh so do its
    inverses (20 updates in a buffer of 24 slots)."""
    hp = _hyper()
    hist = _history(20)

    def learner(form):
        return bandits.make("linucb", K, D, update_form=form, deferred_slots=24)

    @functools.partial(jax.jit, static_argnums=0)
    def feed(form):
        bandit = learner(form)
        state = _feed(bandit, hp, hist)
        u = bandit.theta(state)
        return state, u, bandit.refresh(state, hp)

    ref, theta_ref, _ = feed("set")
    add, theta_add, _ = feed("add")
    chex.assert_trees_all_close(add, ref, rtol=1e-6, atol=1e-7)
    lazy, theta_lazy, flushed = feed("deferred")
    assert int(lazy.pending.count) == 20
    assert not np.allclose(lazy.a_inv, ref.a_inv)  # stale until refresh
    np.testing.assert_allclose(theta_lazy, theta_ref, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(flushed.a_inv, ref.a_inv, rtol=1e-5, atol=1e-6)
    assert int(flushed.pending.count) == 0
    for x in jax.random.normal(jax.random.key(5), (16, D)):  # the same choices
        a_set, _ = learner("set").select(None, ref, x, hp)
        a_lazy, _ = learner("deferred").select(None, lazy, x, hp)
        assert int(a_set) == int(a_lazy)
    assert learner("deferred").max_refresh_every == 24
    assert learner("set").max_refresh_every is None


def test_deferred_overflow_is_loud():
    """A 25th update without refresh in a 24-slot buffer makes theta NaN instead
    of silently dropping a correction; a refresh in time keeps it finite."""
    hp = _hyper()
    bandit = bandits.make("linucb", K, D, update_form="deferred", deferred_slots=24)
    hist = _history(25)
    assert np.isnan(np.asarray(bandit.theta(_feed(bandit, hp, hist)))).all()
    head = tuple(h[:24] for h in hist)
    state = bandit.refresh(_feed(bandit, hp, head), hp)
    x, a, c, p = (h[24] for h in hist)
    state = bandit.update(state, x, a, c, p, hp)
    assert np.isfinite(np.asarray(bandit.theta(state))).all()


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(update_form="fused"), "update_form must be one of"),
        (dict(update_form="deferred", refactor=True), "refactor"),
        (dict(update_form="deferred", deferred_slots=0), "deferred_slots"),
    ],
)
def test_linucb_rejects_bad_update_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        bandits.make("linucb", K, D, **kwargs)


# --------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(alpha=-0.1), "alpha must be >= 0"),
        (dict(alpha=np.nan), "alpha"),
        (dict(reg=0.0), "reg must be > 0"),
        (dict(reg=-1.0), "reg must be > 0"),
        (dict(reg=np.inf), "reg"),
        (dict(epsilon=-0.01), r"epsilon must be in \[0, 1\]"),
        (dict(epsilon=1.5), r"epsilon must be in \[0, 1\]"),
        (dict(epsilon=np.array([0.1, 2.0])), r"epsilon.*\[2.0\]"),
        (dict(gamma=0.0), r"gamma must be in \(0, 1\]"),
        (dict(gamma=1.01), r"gamma must be in \(0, 1\]"),
        (dict(gamma=np.nan), "gamma"),
        (dict(gamma=np.array([0.9, -0.5])), r"gamma.*\[-0.5\]"),
    ],
)
def test_validate_hyper_rejects(kwargs, match):
    with pytest.raises(ValueError, match=match):
        bandits.validate_hyper(**kwargs)


def test_validate_hyper_accepts_edges():
    bandits.validate_hyper(alpha=0.0, reg=1e-6, epsilon=0.0)
    bandits.validate_hyper(alpha=np.array([0.0, 3.0]), reg=1e4, epsilon=1.0)
    bandits.validate_hyper(gamma=1.0)
    bandits.validate_hyper(gamma=np.array([1e-3, 0.99]))


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(name="ucb1"), "unknown algorithm"),
        (dict(dim=0), "dim"),
        (dict(dim=-3), "dim"),
        (dict(dim=2.5), "dim"),
        (dict(num_arms=0), "num_arms"),
    ],
)
def test_make_rejects(kwargs, match):
    args = dict(name="linucb", num_arms=K, dim=D) | kwargs
    with pytest.raises(ValueError, match=match):
        bandits.make(args.pop("name"), **args)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(
    "xx_shape,xc_shape",
    [
        ((K, D, D), (K, D)),
        ((K, D + 1, D + 1), (K, D)),
        ((K - 1, D + 1, D + 1), (K, D + 1)),
    ],
)
def test_init_rejects_bad_prior_shapes(name, xx_shape, xc_shape):
    prior = bandits.Prior(jnp.zeros(xx_shape), jnp.zeros(xc_shape))
    with pytest.raises(ValueError, match="prior has shapes"):
        bandits.make(name, K, D).init(_hyper(), prior)


def test_prior_from_data_known_answer():
    x = np.array([[1.0, 2.0], [3.0, 0.0], [0.0, 1.0]])
    prior = bandits.prior_from_data(x, [0, 1, 0], [1.0, 0.0, 1.0], [0.5, 1.0, 0.25], 2)
    z = np.concatenate([np.ones((3, 1)), x], axis=1)
    np.testing.assert_allclose(
        prior.xx[0], 2 * np.outer(z[0], z[0]) + 4 * np.outer(z[2], z[2])
    )
    np.testing.assert_allclose(prior.xx[1], np.outer(z[1], z[1]))
    np.testing.assert_allclose(prior.xc[0], 2 * z[0] + 4 * z[2])
    np.testing.assert_allclose(prior.xc[1], 0.0)
    assert prior.xx.dtype == prior.xc.dtype == jnp.float32
    nobias = bandits.prior_from_data(
        x, [0, 1, 0], [1.0, 0.0, 1.0], num_arms=2, bias=False
    )
    chex.assert_shape((nobias.xx, nobias.xc), ((2, 2, 2), (2, 2)))


@pytest.mark.parametrize(
    "change,match",
    [
        (dict(contexts=np.zeros(5)), r"contexts must be \[n, d\]"),
        (dict(actions=np.zeros(4, int)), "actions"),
        (dict(losses=np.zeros((5, 1))), "losses"),
        (dict(propensities=np.ones(4)), "propensities must be"),
        (
            dict(actions=np.array([0, 1, 6, 0, 0])),
            r"actions must be integers in \[0, 6\)",
        ),
        (dict(actions=np.array([0, -1, 0, 0, 0])), "actions must be integers"),
        (dict(actions=np.zeros(5)), "actions must be integers"),
        (dict(propensities=np.array([0.5, 0.0, 1, 1, 1])), r"propensities must lie"),
        (dict(propensities=np.array([0.5, 1.5, 1, 1, 1])), r"propensities must lie"),
        (dict(losses=np.array([0, np.nan, 0, 0, 0])), "finite"),
        (dict(contexts=np.full((5, 2), np.inf)), "finite"),
    ],
)
def test_prior_from_data_rejects(change, match):
    args = (
        dict(
            contexts=np.zeros((5, 2)),
            actions=np.zeros(5, int),
            losses=np.zeros(5),
            propensities=np.ones(5),
        )
        | change
    )
    with pytest.raises(ValueError, match=match):
        bandits.prior_from_data(**args, num_arms=6)


def test_make_for_runner_picks_linucb_write_back_by_width():
    """Runner-stepped LinUCB defers its write-back from d' = 256 on; ``make``
    and explicit options keep theirs; egreedy has no such option."""
    form = lambda b: dict(b.options).get("update_form")  # noqa: E731
    assert form(bandits.make_for_runner("linucb", K, 128)) == "set"
    wide = bandits.make_for_runner("linucb", K, 255)  # d' = 256 with the bias
    assert form(wide) == "deferred" and wide.max_refresh_every == 32
    assert form(bandits.make("linucb", K, 512)) == "set"
    assert form(bandits.make_for_runner("linucb", K, 512, update_form="add")) == "add"
    assert form(bandits.make_for_runner("linucb", K, 512, refactor=True)) == "set"
    assert bandits.make_for_runner("egreedy", K, 512).max_refresh_every is None
