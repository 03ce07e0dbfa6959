"""Sweep engine: grid construction, chunk invariance, resume, compile count."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import bandits, chunks
from mjx_bite.bandits.base import Hyper
from mjx_bite.envs.synthetic import make_synthetic
from mjx_bite.learner_rows import distinct_rows
from mjx_bite.run import log_checkpoints, make_run
from mjx_bite.sweep import (
    auto_chunk_size,
    build_grid,
    learner_keys,
    run_grid,
)

HORIZON = 120
CHECKPOINTS = log_checkpoints(HORIZON, 10)


@pytest.fixture(scope="module")
def synthetic():
    return make_synthetic(jax.random.key(3), 8, pool_size=64)


def test_grid_is_cartesian_and_drops_unused_axes():
    axes = dict(alpha=(0.1, 1.0), reg=(1.0, 10.0, 100.0), epsilon=(0.0, 0.5))
    lin = build_grid("linucb", axes, num_seeds=4)
    assert len(lin.points) == 6 and lin.seed.shape == (24,)
    assert all(p["epsilon"] is None for p in lin.points)
    eg = build_grid("egreedy", axes, num_seeds=4)
    assert len(eg.points) == 6 and all(p["alpha"] is None for p in eg.points)
    # seed s is the same seed index at every grid point (common random numbers)
    np.testing.assert_array_equal(lin.seed.reshape(6, 4), np.tile(np.arange(4), (6, 1)))


@pytest.mark.parametrize(
    "axes, message",
    [
        (dict(alpha=(-0.1,)), "alpha"),
        (dict(reg=(0.0,)), "reg"),
        (dict(epsilon=(1.5,)), "epsilon"),
        (dict(beta=(1.0,)), "unknown hyperparameter"),
        (dict(gamma=(0.9, 1.5)), r"gamma must be in \(0, 1\]"),
    ],
)
def test_grid_rejects_bad_values(axes, message):
    algorithm = "egreedy" if "epsilon" in axes else "linucb"
    algorithm = "dlinucb" if "gamma" in axes else algorithm
    with pytest.raises(ValueError, match=message):
        build_grid(algorithm, axes, num_seeds=2)


def test_chunk_size_does_not_change_results(synthetic, tmp_path):
    env, params = synthetic
    bandit = bandits.make("egreedy", 6, 8)
    grid = build_grid("egreedy", dict(epsilon=(0.0, 0.2, 0.5)), num_seeds=3)
    whole = run_grid(
        bandit, env, params, grid, HORIZON, checkpoints=CHECKPOINTS, progress=False
    )
    chunked = run_grid(
        bandit,
        env,
        params,
        grid,
        HORIZON,
        checkpoints=CHECKPOINTS,
        chunk_size=4,
        progress=False,
        resume_dir=tmp_path,
    )
    np.testing.assert_array_equal(whole.action_counts, chunked.action_counts)
    np.testing.assert_allclose(whole.regret, chunked.regret, rtol=1e-6, atol=1e-5)
    assert len(list(tmp_path.glob("*_chunk*.npz"))) == 3
    # a re-run loads the finished chunks instead of recomputing them
    again = run_grid(
        bandit,
        env,
        params,
        grid,
        HORIZON,
        checkpoints=CHECKPOINTS,
        chunk_size=4,
        progress=False,
        resume_dir=tmp_path,
    )
    np.testing.assert_array_equal(again.action_counts, chunked.action_counts)


def test_resume_chunks_are_keyed_by_learner_options(synthetic, tmp_path):
    """Finished chunks of one learner are not reused for the same grid under a
    different static option (here: unweighted egreedy)."""
    env, params = synthetic
    grid = build_grid("egreedy", dict(epsilon=(0.3,)), num_seeds=4)
    for weighted in (True, False):
        run_grid(
            bandits.make("egreedy", 6, 8, importance_weighted=weighted),
            env,
            params,
            grid,
            HORIZON,
            checkpoints=CHECKPOINTS,
            progress=False,
            resume_dir=tmp_path,
        )
    assert len(list(tmp_path.glob("*_chunk*.npz"))) == 2


def test_paired_seeds_share_streams(synthetic):
    """With alpha = 0 twice, two grid points with the same seed act identically."""
    env, params = synthetic
    bandit = bandits.make("linucb", 6, 8)
    grid = build_grid("linucb", dict(alpha=(0.0, 0.0)), num_seeds=2)
    m = run_grid(
        bandit, env, params, grid, HORIZON, checkpoints=CHECKPOINTS, progress=False
    )
    np.testing.assert_array_equal(m.action_counts[:2], m.action_counts[2:])
    assert not np.array_equal(m.action_counts[0], m.action_counts[1])


def test_one_compile_per_structural_choice(synthetic, monkeypatch):
    env, params = synthetic
    bandit = bandits.make("linucb", 6, 8)
    traces = []
    original = bandit.init

    def counting_init(*args, **kwargs):
        traces.append(1)
        return original(*args, **kwargs)

    bandit = bandit._replace(init=counting_init)
    grid = build_grid("linucb", dict(alpha=(0.0, 0.1, 1.0)), num_seeds=3)
    run_grid(
        bandit,
        env,
        params,
        grid,
        HORIZON,
        checkpoints=CHECKPOINTS,
        chunk_size=2,
        progress=False,
    )
    assert len(traces) == 1  # 5 chunks, one trace


def test_auto_chunk_fits_budget():
    big = bandits.make("linucb", 6, 2048)
    chunk = auto_chunk_size(big, 1000, 10_000, 1, budget=8 * 1024**3)
    assert 1 <= chunk < 10_000
    assert chunk * 3 * 6 * 2049**2 * 4 <= 8 * 1024**3
    assert auto_chunk_size(big, 1000, 10_000, 4, budget=8 * 1024**3) % 4 == 0


def test_distinct_rows_pads_and_indexes():
    rows = np.array([[1.0, 2.0], [3.0, 4.0], [1.0, 2.0], [3.0, 4.0], [5.0, 0.0]])
    distinct, which = distinct_rows(rows, 5)
    assert distinct.shape == (5, 2) and which.dtype == np.int32
    np.testing.assert_array_equal(distinct[which], rows)
    assert len(np.unique(distinct, axis=0)) == 3
    with pytest.raises(ValueError, match="exceed"):
        distinct_rows(rows, 2)


def _random_prior(seed, k=6, width=9):
    """A warm start of 20 random rows per arm (width 9: d = 8 plus the bias)."""
    rng = np.random.default_rng(seed)
    rows = rng.normal(size=(k, 20, width)).astype(np.float32)
    return bandits.Prior(
        xx=jnp.asarray(np.einsum("kni,knj->kij", rows, rows)),
        xc=jnp.asarray(rng.uniform(size=(k, width)).astype(np.float32)),
    )


def test_warm_started_chunks_equal_learners_run_alone(synthetic, monkeypatch):
    """Each chunk builds one initial state per distinct hyper row; learner i
    must still equal the same learner initialised and run on its own."""
    env, params = synthetic
    prior = _random_prior(seed=0)
    bandit = bandits.make("linucb", 6, 8)
    grid = build_grid("linucb", dict(alpha=(0.1, 1.0), reg=(0.5, 10.0)), num_seeds=3)
    calls = []
    monkeypatch.setattr(
        chunks,
        "distinct_rows",
        lambda *a: calls.append(1) or distinct_rows(*a),
    )
    swept = run_grid(
        bandit, env, params, grid, HORIZON, checkpoints=CHECKPOINTS, prior=prior,
        chunk_size=7, progress=False,
    )  # fmt: skip
    assert len(calls) == 2  # both chunks (3 and 2 grid points) shared their inits
    unshared = run_grid(
        bandit, env, params, grid, HORIZON, checkpoints=CHECKPOINTS, prior=prior,
        chunk_size=7, progress=False, share_init=False,
    )  # fmt: skip
    assert len(calls) == 2
    np.testing.assert_array_equal(swept.action_counts, unshared.action_counts)
    run_one = jax.jit(make_run(bandit, env, HORIZON, checkpoints=CHECKPOINTS))
    for i in (0, 4, 7, 11):  # chunks of 7 mix grid points
        hp = Hyper(*(leaf[i] for leaf in grid.hyper))
        key = learner_keys(grid.seed[i : i + 1], 0)[0]
        alone = run_one(params, hp, key, prior)
        np.testing.assert_array_equal(swept.action_counts[i], alone.action_counts)
        np.testing.assert_allclose(swept.regret[i], alone.regret, rtol=1e-5, atol=1e-5)


def test_init_reads_and_the_start_cache():
    """A warm start's init reads reg and strength alone; the cache rebuilds only
    when the program, its argument or the rows where init reads change."""
    from mjx_bite.learner_rows import StartCache, init_reads, init_table, trace_init

    k, width = 6, 9
    prior = bandits.Prior(xx=jnp.zeros((k, width, width)), xc=jnp.zeros((k, width)))
    traced = trace_init(bandits.make("egreedy", k, 8).init, prior)
    reads = init_reads(traced)
    assert list(np.asarray(Hyper._fields)[reads]) == ["reg", "strength"]
    rows = np.asarray([[0.1, 1, 0, 1, 5], [0.5, 1, 0.2, 1, 5]], np.float32)
    masked = init_table(rows, reads)
    assert (masked[0] == masked[1]).all() and masked[0, 1] == 1.0
    cache, builds = StartCache(), []
    key = StartCache.program_key(traced, prior, jax.devices())
    for r in (masked, masked, masked[:1], masked[:1]):  # U stays in the key
        cache.get(key, r, lambda: builds.append(1) or len(builds))
    assert len(builds) == 2
    other = bandits.Prior(xx=jnp.ones((k, width, width)), xc=jnp.zeros((k, width)))
    assert StartCache.program_key(traced, other, jax.devices()) != key


def _count_start_builds(monkeypatch) -> list:
    """A list that gains one entry each time a StartCache builds a set of states."""
    from mjx_bite.learner_rows import StartCache

    builds = []
    get = StartCache.get
    monkeypatch.setattr(
        StartCache,
        "get",
        lambda self, key, rows, build: get(
            self, key, rows, lambda: builds.append(1) or build()
        ),
    )
    return builds


def test_grids_over_one_prior_build_their_initial_states_once(synthetic, monkeypatch):
    """Chunks (and algorithms, through a shared cache) whose rows differ only
    where init reads nothing (epsilon here) build one set of initial states,
    with the results of learners that each build their own."""
    from mjx_bite.learner_rows import StartCache

    env, params = synthetic
    prior = _random_prior(seed=1)
    grid = build_grid("egreedy", dict(epsilon=(0.0, 0.1), reg=(2.0,)), num_seeds=6)
    builds = _count_start_builds(monkeypatch)
    cache = StartCache()
    out = {}
    for name in ("egreedy", "egreedy"):  # a second grid over the same prior
        out[name] = run_grid(
            bandits.make(name, 6, 8), env, params, grid, HORIZON,
            checkpoints=CHECKPOINTS, prior=prior, chunk_size=4, progress=False,
            start_cache=cache,
        )  # fmt: skip
    assert len(builds) == 1  # three chunks of [eps 0 | eps 0.1] rows, two grids
    unshared = run_grid(
        bandits.make("egreedy", 6, 8), env, params, grid, HORIZON,
        checkpoints=CHECKPOINTS, prior=prior, chunk_size=4, progress=False,
        share_init=False,
    )  # fmt: skip
    np.testing.assert_array_equal(out["egreedy"].action_counts, unshared.action_counts)


def test_batches_of_initial_states_agree_bit_for_bit():
    """What start_width rests on: a warm-started init batched over two or more
    rows gives each row the same bits whatever the batch holds besides it."""
    from mjx_bite.learner_rows import start_width

    prior = _random_prior(seed=2)
    init = jax.jit(jax.vmap(bandits.make("linucb", 6, 8).init, in_axes=(0, None)))

    def states(regs):
        n = len(regs)
        hp = Hyper(
            alpha=jnp.zeros(n), reg=jnp.asarray(regs, jnp.float32),
            epsilon=jnp.zeros(n), gamma=jnp.ones(n), strength=jnp.full(n, 5.0),
        )  # fmt: skip
        return jax.device_get(init(hp, prior))

    pair, mixed = states([0.5, 10.0]), states([10.0, 10.0, 3.0, 0.5])
    for i, j in ((0, 3), (1, 0), (1, 1)):
        for a, b in zip(jax.tree.leaves(pair), jax.tree.leaves(mixed)):
            np.testing.assert_array_equal(a[i], b[j])
    assert [start_width(1, 1), start_width(4, 1), start_width(6, 3)] == [1, 2, 3]


def test_a_chunk_builds_one_state_per_row_where_init_reads(synthetic, monkeypatch):
    """LinUCB's alpha x reg chunk builds one state per reg (init reads no alpha),
    with the results of learners that each build their own."""
    from mjx_bite.learner_rows import StartCache

    env, params = synthetic
    prior = _random_prior(seed=3)
    grid = build_grid("linucb", dict(alpha=(0.1, 1.0, 2.0), reg=(0.5, 10.0)), 2)
    shapes = []
    get = StartCache.get
    monkeypatch.setattr(
        StartCache,
        "get",
        lambda self, key, rows, build: (
            shapes.append(rows.shape) or get(self, key, rows, build)
        ),
    )
    kw = dict(checkpoints=CHECKPOINTS, prior=prior, chunk_size=12, progress=False)
    bandit = bandits.make("linucb", 6, 8)
    shared = run_grid(bandit, env, params, grid, HORIZON, **kw)
    assert shapes == [(2, len(Hyper._fields))]
    alone = run_grid(bandit, env, params, grid, HORIZON, share_init=False, **kw)
    np.testing.assert_array_equal(shared.action_counts, alone.action_counts)
    np.testing.assert_allclose(shared.regret, alone.regret, rtol=1e-5, atol=1e-5)


def test_chunks_that_start_alike_run_together(synthetic, monkeypatch):
    """Chunks of one grid point each (alpha-major) run grouped by reg, so the
    one-entry start cache builds one set per reg, not one per point."""

    env, params = synthetic
    grid = build_grid("linucb", dict(alpha=(0.1, 1.0), reg=(0.5, 10.0)), 2)
    builds = _count_start_builds(monkeypatch)
    kw = dict(checkpoints=CHECKPOINTS, prior=_random_prior(seed=4), chunk_size=2)
    bandit = bandits.make("linucb", 6, 8)
    shared = run_grid(bandit, env, params, grid, HORIZON, progress=False, **kw)
    assert len(builds) == 2  # four chunks, two regs
    alone = run_grid(
        bandit, env, params, grid, HORIZON, progress=False, share_init=False, **kw
    )
    np.testing.assert_array_equal(shared.action_counts, alone.action_counts)
    np.testing.assert_allclose(shared.regret, alone.regret, rtol=1e-5, atol=1e-5)
