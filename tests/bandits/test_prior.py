"""Warm-start forms and strength: prior_from_data, the learners' use of a prior."""

import chex
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import bandits
from mjx_bite.bandits import pooled, reference, ridge
from mjx_bite.bandits.egreedy import EGreedyState
from mjx_bite.bandits.linucb import LinUCBState
from mjx_bite.envs.synthetic import make_synthetic
from mjx_bite.stream import replay
from mjx_bite.sweep import build_grid
from tests.forms import assert_forms_agree

K, D = 4, 3
# the learners whose warm start the published code defines (and whose states
# these tests read); the other learners scale their prior the same way
# (test_every_learner_scales_its_prior)
NAMES = ("egreedy", "linucb")


def _logged(num=40, dim=D, seed=1):
    """Logged rows (contexts, actions, losses, propensities) and DR vectors [n, K]."""
    rng = np.random.default_rng(seed)
    xs = rng.normal(size=(num, dim)).astype(np.float32)
    actions = rng.integers(0, K, num).astype(np.int32)
    losses = rng.integers(0, 2, num).astype(np.float32)
    probs = rng.uniform(0.25, 1.0, num).astype(np.float32)
    dm = rng.uniform(size=(num, K))
    dr = dm.copy()
    dr[np.arange(num), actions] += (losses - dm[np.arange(num), actions]) / probs
    return (xs, actions, losses, probs), dr


def _published(num=40, dim=D, seed=1):
    rows, dr = _logged(num, dim, seed)
    return bandits.prior_from_data(*rows, num_arms=K, form="published", loss_vectors=dr)


def _weighted(num=40, dim=D, seed=1):
    return bandits.prior_from_data(*_logged(num, dim, seed)[0], num_arms=K)


def _todays_prior(contexts, actions, losses, propensities, num_arms):
    """The weighted prior as prior_from_data computed it before it had forms."""
    x = np.asarray(contexts, np.float64)
    x = np.concatenate([np.ones((x.shape[0], 1)), x], axis=1)
    onehot = (
        np.eye(num_arms)[np.asarray(actions)]
        / np.asarray(propensities, np.float64)[:, None]
    )
    c = np.asarray(losses, np.float64)
    xx = np.einsum("nk,ni,nj->kij", onehot, x, x)
    xc = np.einsum("nk,n,ni->ki", onehot, c, x)
    return np.asarray(xx, np.float32), np.asarray(xc, np.float32)


def _hyper(alpha=0.5, reg=1.0, epsilon=0.0, strength=np.inf):
    return bandits.Hyper(
        alpha=jnp.float32(alpha),
        reg=jnp.float32(reg),
        epsilon=jnp.float32(epsilon),
        strength=jnp.float32(strength),
    )


# ----------------------------------------------------------- prior_from_data


@pytest.mark.parametrize(
    "num,dim,seed", [(40, D, 1), (12, D, 0), (300, 24, 2), (120, 128, 3)]
)
def test_weighted_form_is_todays_prior_bitwise(num, dim, seed):
    rows = _logged(num, dim, seed)[0]
    prior = bandits.prior_from_data(*rows, num_arms=K)
    xx, xc = _todays_prior(*rows, K)
    np.testing.assert_array_equal(np.asarray(prior.xx), xx)
    np.testing.assert_array_equal(np.asarray(prior.xc), xc)
    assert prior.theta0 is None
    np.testing.assert_allclose(
        prior.weight, np.bincount(rows[1], 1.0 / rows[3], K), rtol=1e-6
    )


@pytest.mark.parametrize("num,dim", [(300, 24), (90, 257)])
@pytest.mark.parametrize("policy", ["uniform", "random"])
def test_weighted_sums_are_the_einsum_float64_bitwise(num, dim, policy):
    """Both paths of _weighted_sums (XLA for weights 1/p = K, the per-arm einsum
    for others) give the float64 one-hot einsum's sums bit for bit."""
    from mjx_bite.bandits.prior import _weighted_sums

    rng = np.random.default_rng(num + dim)
    x = rng.normal(size=(num, dim)).astype(np.float32).astype(np.float64)
    x = np.concatenate([np.ones((num, 1)), x], axis=1)
    a = rng.integers(0, K, num)
    p = np.full(num, 1.0 / K) if policy == "uniform" else rng.uniform(0.2, 1.0, num)
    c = rng.integers(0, 2, num).astype(np.float64)
    w = np.eye(K)[a] / p[:, None]
    xx, xc = _weighted_sums(x, a, 1.0 / p, c, K)
    assert xx.tobytes() == np.einsum("nk,ni,nj->kij", w, x, x).tobytes()
    assert xc.tobytes() == np.einsum("nk,n,ni->ki", w, c, x).tobytes()


@pytest.mark.parametrize("num", [40, 3], ids=["overdetermined", "underdetermined"])
def test_published_form_known_answer(num):
    """Unweighted statistics of the logged action's rows with l_DR[a] as the loss,
    theta0 the minimum-norm least-squares fit of l_DR on [1, x], weight = rows."""
    (xs, actions, _, _), dr = _logged(num)
    prior = _published(num)
    z = np.concatenate([np.ones((num, 1)), xs.astype(np.float64)], axis=1)
    for a in range(K):
        mine = actions == a
        np.testing.assert_allclose(prior.xx[a], z[mine].T @ z[mine], rtol=1e-6)
        np.testing.assert_allclose(
            prior.xc[a], z[mine].T @ dr[mine, a], rtol=1e-5, atol=1e-6
        )
    theta0 = (np.linalg.pinv(z) @ dr).T  # minimum norm also when d' > n
    np.testing.assert_allclose(prior.theta0, theta0, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(prior.weight, np.bincount(actions, minlength=K))
    assert prior.xx.dtype == prior.theta0.dtype == prior.weight.dtype == jnp.float32


def test_marginal_form_is_each_arms_weighted_failure_rate():
    """ "marginal" holds only the bias feature's entries: xx_a[0, 0] = sum 1/p and
    xc_a[0] = sum c / p over arm a's rows, every other entry zero; the same
    weight as "weighted"; a learner on it scores every context with its arm's
    weighted failure rate (ridge-shrunk)."""
    xs, actions, losses, probs = _logged()[0]
    prior = bandits.prior_from_data(
        xs, actions, losses, probs, num_arms=K, form="marginal"
    )
    w = np.eye(K)[actions] / probs.astype(np.float64)[:, None]  # [n, K]
    xx = np.zeros((K, D + 1, D + 1))
    xx[:, 0, 0] = w.sum(0)
    xc = np.zeros((K, D + 1))
    xc[:, 0] = w.T @ losses
    np.testing.assert_allclose(prior.xx, xx, rtol=1e-6)
    np.testing.assert_allclose(prior.xc, xc, rtol=1e-6)
    np.testing.assert_allclose(prior.weight, _weighted().weight, rtol=1e-6)
    assert prior.theta0 is None
    reg, x = 1e-3, np.concatenate([[1.0], xs[0]])
    state = bandits.make("linucb", K, D).init(_hyper(reg=reg), prior)
    mean = np.einsum("kij,kj,i->k", np.asarray(state.a_inv, np.float64), state.b, x)
    np.testing.assert_allclose(mean, xc[:, 0] / (xx[:, 0, 0] + reg), rtol=1e-4)


def test_marginal_form_needs_the_bias_feature():
    with pytest.raises(ValueError, match="'marginal' needs the bias feature"):
        bandits.prior_from_data(*_logged()[0], num_arms=K, form="marginal", bias=False)


def test_none_form_is_no_prior():
    assert bandits.prior_from_data(*_logged()[0], num_arms=K, form="none") is None


@pytest.mark.parametrize(
    "change,match",
    [
        (dict(form="dr"), "prior form must be one of"),
        (dict(form="published"), r"needs loss_vectors \[40, 4\]"),
        (dict(form="published", loss_vectors=np.zeros((40, 3))), "loss_vectors"),
        (dict(form="published", loss_vectors=np.full((40, 4), np.nan)), "finite"),
        (dict(loss_vectors=np.zeros((40, 4))), "only by form 'published'"),
        (dict(form="none", actions=np.zeros(39, int)), "actions"),
    ],
)
def test_prior_from_data_rejects_form(change, match):
    xs, actions, losses, probs = _logged()[0]
    args = dict(contexts=xs, actions=actions, losses=losses, propensities=probs)
    with pytest.raises(ValueError, match=match):
        bandits.prior_from_data(**(args | change), num_arms=K)


# ------------------------------------------------------------------ strength


@pytest.mark.parametrize("value", [0.0, -1.0, np.nan, np.array([np.inf, 0.0])], ids=str)
def test_bad_strength_is_rejected_by_name(value):
    with pytest.raises(ValueError, match="strength must be > 0"):
        bandits.validate_hyper(strength=value)
    with pytest.raises(ValueError, match="strength"):
        build_grid("linucb", dict(strength=np.atleast_1d(value).tolist()), 2)
    contexts, losses = np.zeros((5, D)), np.zeros((5, K))
    with pytest.raises(ValueError, match="strength"):
        replay("linucb", contexts, losses, strength=value)


def test_strength_accepts_inf_and_positive():
    bandits.validate_hyper(strength=np.inf)
    bandits.validate_hyper(strength=np.array([1e-3, 5.0, np.inf]))
    grid = build_grid("egreedy", dict(strength=(1.0, np.inf)), 2)
    np.testing.assert_array_equal(grid.hyper.strength, [1.0, 1.0, np.inf, np.inf])


def _stream(num=60, seed=5):
    rng = np.random.default_rng(seed)
    contexts = rng.normal(size=(num, D)).astype(np.float32)
    table = (rng.uniform(size=(num, K)) < 0.5).astype(np.float32)
    return contexts, table


def _loop(bandit, key):
    """fn(hp, prior, contexts, table): a learner run on a loss table (lax.scan),
    returning the final state and per round (action, prob, and egreedy's draws:
    explore uniform, explore arm)."""

    def fn(hp, prior, contexts, table):
        def step(state, inp):
            t, x, row = inp
            key_t = jax.random.fold_in(key, t)
            action, prob = bandit.select(key_t, state, x, hp)
            key_explore, key_arm = jax.random.split(key_t)
            draws = (
                jax.random.uniform(key_explore),
                jax.random.randint(key_arm, (), 0, K, jnp.int32),
            )
            state = bandit.update(state, x, action, row[action], prob, hp)
            return state, (action, prob, *draws)

        ts = jnp.arange(contexts.shape[0], dtype=jnp.int32)
        return jax.lax.scan(step, bandit.init(hp, prior), (ts, contexts, table))

    return fn


def _closed_loop(bandit, hp, prior, contexts, table, key):
    """`_loop` jitted, with numpy outputs."""
    fn = jax.jit(_loop(bandit, key))
    state, out = fn(hp, prior, jnp.asarray(contexts), jnp.asarray(table))
    return state, tuple(np.asarray(v) for v in out)


def _todays_init(bandit, hp, prior):
    """The state `init` built before strength and theta0 existed."""
    width = bandit.dim + 1
    a_inv, b, _ = ridge.initial_statistics(
        bandit.num_arms, width, hp.reg, bandits.Prior(prior.xx, prior.xc)
    )
    count = jnp.zeros((bandit.num_arms,), jnp.int32)
    if bandit.name == "linucb":
        return LinUCBState(a_inv, b, None, count)
    theta = jnp.einsum("kij,kj->ki", a_inv, b)
    return EGreedyState(a_inv, b, theta, None, count)


@pytest.mark.parametrize("name", NAMES)
def test_infinite_strength_is_todays_prior_bitwise(name, key):
    """strength = inf (Python or traced) gives the state today's init gave, and the
    same actions and final state, bitwise."""
    prior = _weighted()
    hp = _hyper(epsilon=0.3)  # traced inf inside the jitted run
    bandit = bandits.make(name, K, D)
    contexts, table = _stream()
    chex.assert_trees_all_equal(
        bandit.init(hp._replace(strength=float("inf")), prior),
        jax.jit(bandit.init)(hp, prior),
        jax.jit(_todays_init, static_argnums=0)(bandit, hp, prior),
    )

    today = bandit._replace(init=lambda hp, prior: _todays_init(bandit, hp, prior))
    got = _closed_loop(bandit, hp, prior, contexts, table, key)
    want = _closed_loop(today, hp, prior, contexts, table, key)
    chex.assert_trees_all_equal(got, want)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("form", ["weighted", "marginal", "published"])
def test_finite_strength_scales_each_arm_to_n_attempts(name, form):
    """strength = n multiplies arm a's xx and xc by n / weight_a (weight: rows for
    "published", sum of 1/p for "weighted"); theta0 is not scaled; an arm with no
    prior rows keeps its zero statistics."""
    rows, dr = _logged(30)
    keep = rows[1] != 3  # arm 3 has no prior rows
    rows = tuple(v[keep] for v in rows)
    extra = dict(loss_vectors=dr[keep]) if form == "published" else {}
    prior = bandits.prior_from_data(*rows, num_arms=K, form=form, **extra)
    if form == "published":
        weight = np.bincount(rows[1], minlength=K).astype(np.float64)
    else:
        weight = np.bincount(rows[1], 1.0 / rows[3].astype(np.float64), K)
    assert weight[3] == 0
    n, reg = 5.0, 2.0
    scale = np.where(weight > 0, n / np.maximum(weight, 1e-300), 1.0)
    xx = np.asarray(prior.xx, np.float64) * scale[:, None, None]
    xc = np.asarray(prior.xc, np.float64) * scale[:, None]
    state = bandits.make(name, K, D).init(_hyper(reg=reg, strength=n), prior)
    np.testing.assert_allclose(
        state.a_inv, np.linalg.inv(xx + reg * np.eye(D + 1)), rtol=1e-5, atol=1e-6
    )
    np.testing.assert_allclose(state.b, xc, rtol=1e-6, atol=1e-7)
    np.testing.assert_array_equal(state.b[3], 0.0)
    if form == "published":
        np.testing.assert_array_equal(state.theta0, prior.theta0)
    # the arm weighs as n attempts: the (bias, bias) entry of A_a - reg I sums
    # the rows' weights
    gram = np.linalg.inv(np.asarray(state.a_inv, np.float64)) - reg * np.eye(D + 1)
    np.testing.assert_allclose(gram[:3, 0, 0], n, rtol=1e-4)
    # the float64 reference scales the same way
    ref = reference.init(K, D, bandits.Hyper(reg=reg, strength=n), prior)
    np.testing.assert_allclose(ref.a_inv, state.a_inv, rtol=1e-5, atol=1e-6)


def test_finite_strength_on_a_prior_without_weight_is_loud():
    prior = _weighted()
    bare = bandits.Prior(prior.xx, prior.xc)
    state = bandits.make("linucb", K, D).init(_hyper(strength=5.0), bare)
    assert np.isnan(np.asarray(state.b)).all()


# ------------------------------------------------- "published": the original


def _original(name, hp, prior, contexts, table, draws):
    """The float64 transcription of the published update order, closed loop."""
    state = reference.init_published(K, D, hp, prior)
    actions, probs = [], []
    for t in range(contexts.shape[0]):
        x = reference.augment(contexts[t], True)
        score = reference.scores(name, state, x, hp)
        action, prob = reference.decide(name, score, hp, draws[0][t], draws[1][t])
        weight = 1.0 / prob if name == "egreedy" else 1.0
        reference.update_published(state, x, action, float(table[t, action]), weight)
        actions.append(action)
        probs.append(prob)
    return state, np.asarray(actions), np.asarray(probs)


@pytest.mark.parametrize(
    "name,epsilon,num_rows,options",
    [
        ("linucb", 0.0, 40, {}),
        ("linucb", 0.0, 3, {}),
        ("linucb", 0.0, 40, dict(update_form="add")),
        ("linucb", 0.0, 40, dict(update_form="deferred", deferred_slots=64)),
        ("egreedy", 0.0, 40, {}),
        ("egreedy", 0.3, 40, {}),
        ("egreedy", 0.3, 3, {}),
    ],
    ids=[
        "linucb", "linucb-underdetermined", "linucb-add", "linucb-deferred",
        "greedy", "egreedy", "egreedy-underdetermined",
    ],
)  # fmt: skip
@pytest.mark.parametrize("strength", [np.inf, 4.0], ids=["inf", "n4"])
def test_published_equals_original_update_order(
    name, epsilon, num_rows, options, strength
):
    """Closed loop on one stream: the JAX learner under a "published" prior takes
    the float64 transcription's actions, with its probabilities, and ends with the
    same theta (theta0 for arms never played) and, for played arms, A^-1."""
    prior = _published(num_rows)
    contexts, table = _stream()
    hp = _hyper(alpha=0.5, reg=1.0, epsilon=epsilon, strength=strength)
    hp64 = bandits.Hyper(*(float(v) for v in hp))
    bandit = bandits.make(name, K, D, **options)
    state, (actions, probs, u, arm) = _closed_loop(
        bandit, hp, prior, contexts, table, jax.random.key(3)
    )
    ref, ref_actions, ref_probs = _original(
        name, hp64, prior, contexts, table, (u, arm)
    )
    np.testing.assert_array_equal(actions, ref_actions)
    np.testing.assert_allclose(probs, ref_probs, rtol=1e-6)
    np.testing.assert_allclose(bandit.theta(state), ref.theta, rtol=2e-4, atol=2e-5)
    played = ref.count > 0
    np.testing.assert_array_equal(np.asarray(state.count), ref.count)
    a_inv = np.asarray(bandit.refresh(state, hp).a_inv)  # deferred: flushed
    np.testing.assert_allclose(a_inv[played], ref.a_inv[played], rtol=2e-4, atol=2e-5)
    # the override mattered: before its first play an arm's score is theta0's
    first = reference.scores(name, reference.init_published(K, D, hp64, prior),
                             reference.augment(contexts[0], True), hp64)  # fmt: skip
    usual = reference.init(K, D, hp64, prior._replace(theta0=None))
    assert not np.allclose(
        first, reference.scores(name, usual, reference.augment(contexts[0], True), hp64)
    )
    # and reference.run follows the same transcription
    forced = (ref_actions, table[np.arange(len(table)), ref_actions], ref_probs)
    hist = reference.run(
        name, contexts, hp64, forced=forced, num_arms=K, prior=prior,
        explore_u=u, explore_arm=arm,
    )  # fmt: skip
    np.testing.assert_array_equal(hist.actions, ref_actions)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("form", ["weighted", "published"])
def test_vmapped_strength_equals_single_learners(name, form, key):
    """Learner i of a vmapped batch with per-learner strength equals it alone."""
    prior = _published() if form == "published" else _weighted()
    bandit = bandits.make(name, K, D)
    contexts, table = _stream(30)
    num = 3
    hp = bandits.Hyper(
        alpha=jnp.full((num,), 0.5, jnp.float32),
        reg=jnp.asarray([1.0, 1.0, 3.0], jnp.float32),
        epsilon=jnp.full((num,), 0.2, jnp.float32),
        strength=jnp.asarray([np.inf, 2.0, 50.0], jnp.float32),
    )
    hp = bandits.broadcast_hyper(hp, num)
    loop = _loop(bandit, key)
    run = jax.vmap(lambda h: loop(h, prior, contexts, table)[1][0])
    batched = np.asarray(jax.jit(run)(hp))
    for i in range(num):
        hp_i = jax.tree.map(lambda v, i=i: v[i], hp)
        _, (alone, *_) = _closed_loop(bandit, hp_i, prior, contexts, table, key)
        np.testing.assert_array_equal(batched[i], alone)
    assert len({tuple(b) for b in batched}) > 1  # the strengths change the run


# ----------------------------------------------------------- pool coordinates


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("strength", [np.inf, 3.0], ids=["inf", "n3"])
def test_pooled_agrees_with_dense_under_published_prior(name, strength):
    """Pool coordinates carry theta0 as Z theta0: teacher-forced scores equal the
    float64 transcription's, and a grid takes the dense learner's actions."""
    dim, m, horizon = 24, 10, 120
    rng = np.random.default_rng(0)
    pool = rng.normal(size=(m, dim)).astype(np.float32)
    rows = rng.integers(0, m, horizon)
    forced = (
        rng.integers(0, K, horizon),
        (rng.uniform(size=horizon) < 0.4).astype(np.float64),
        rng.choice([0.25, 0.5, 1.0], horizon),
    )
    (xs, acts, losses, probs), dr = _logged(40, dim, seed=4)
    prior = bandits.prior_from_data(
        xs, acts, losses, probs, num_arms=K, form="published", loss_vectors=dr
    )
    hp = bandits.Hyper(alpha=0.7, reg=2.0, epsilon=0.1, strength=strength)
    ref = reference.run(name, pool[rows], hp, forced=forced, num_arms=K, prior=prior)
    bandit = pooled.make_pooled(name, K, dim, m)
    hp32 = bandits.Hyper(*(jnp.float32(v) for v in hp))
    state = bandit.init(hp32, pooled.Pool(jnp.asarray(pool), prior))

    def step(state, inp):
        j, a, c, p = inp
        score = pooled.pool_scores(state, j, hp32, name == "linucb")
        return bandit.update(state, j, a, c, p, hp32), score

    xs_scan = (
        jnp.asarray(rows, jnp.int32),
        jnp.asarray(forced[0], jnp.int32),
        jnp.asarray(forced[1], jnp.float32),
        jnp.asarray(forced[2], jnp.float32),
    )
    _, scores = jax.jit(lambda s: jax.lax.scan(step, s, xs_scan))(state)
    np.testing.assert_allclose(np.asarray(scores), ref.scores, rtol=2e-4, atol=2e-4)

    env, params = make_synthetic(jax.random.key(3), dim, pool_size=m, num_arms=K)
    axes = dict(alpha=(0.1, 1.0), epsilon=(0.0, 0.2), strength=(strength, 10.0))
    grid = build_grid(name, axes, num_seeds=2)
    assert_forms_agree(bandits.make_for_runner(name, K, dim), env, params, grid,
                       60, prior)  # fmt: skip


@pytest.mark.parametrize("name", NAMES)
def test_replay_sweeps_strength_per_learner(name):
    """replay's strength broadcasts like the hyperparameters: learner i of an
    array call equals a scalar call with its strength."""
    contexts, table = _stream(40)
    prior = _published()
    hp = dict(alpha=0.5, reg=1.0, epsilon=0.2)
    strengths = np.array([np.inf, 2.0, 30.0])
    many = replay(name, contexts, table, prior=prior, strength=strengths, **hp)
    for i, n in enumerate(strengths):
        one = replay(name, contexts, table, prior=prior, strength=float(n), **hp)
        np.testing.assert_array_equal(many.actions[i], one.actions)


@pytest.mark.parametrize("name", sorted(bandits.ALGORITHMS))
def test_every_learner_scales_its_prior(name):
    """Every registered learner reads Hyper.strength: inf starts from the prior as
    built (bitwise), a finite strength from the scaled statistics."""
    prior = _weighted()
    bandit = bandits.make(name, K, D)
    as_built = bandit.init(_hyper(reg=2.0), prior)
    chex.assert_trees_all_equal(
        bandit.init(_hyper(reg=2.0, strength=float("inf")), prior), as_built
    )
    scaled = bandits.scaled_prior(prior, 5.0)
    chex.assert_trees_all_close(
        bandit.init(_hyper(reg=2.0, strength=5.0), prior),
        bandit.init(_hyper(reg=2.0), scaled),
    )
    assert "strength" in bandits.uses(name)
