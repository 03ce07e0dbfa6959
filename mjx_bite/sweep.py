"""A grid's learner axis (mjx_bite.grid) run in chunks: sharded and resumable.

The engine takes typed values only (a Bandit, an Env and its params, a Grid) and
never sees a ConfigDict. One structural choice (algorithm, d) compiles one program:
the learner axis is cut into chunks of a fixed size (the last one padded), each
chunk is sharded over every visible device along a 1-D mesh, and finished chunks
are saved, so an interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import math
import os
import pathlib
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite import bandits, memory
from mjx_bite.bandits import pooled
from mjx_bite.bandits.base import Bandit, Hyper, Prior
from mjx_bite.chunks import (
    ChunkProgram,
    chunk_args,
    chunk_rows,
    chunk_shapes,
    start_order,
)
from mjx_bite.grid import (  # noqa: F401 - the sweep's grid, re-exported
    HYPER_FIELDS,
    Grid,
    build_grid,
    learner_keys,
)
from mjx_bite.io import (
    atomic_save_npz,
    content_hash,
    load_npz,
    verified,
    write_checksum,
)
from mjx_bite.learner_rows import (
    StartCache,
    hyper_table,
    init_reads,
    init_table,
    start_width,
    trace_init,
)
from mjx_bite.memory import (  # noqa: F401 - the sweep's sizing, re-exported
    CPU_MAX_CHUNK,
    auto_chunk_size,
    default_memory_budget,
    state_bytes,
)
from mjx_bite.run import Env, Metrics, make_run
from mjx_bite.sharding import BatchMesh

POOL_FORMS = ("auto", "dense", "pooled")


def choose_form(
    bandit: Bandit, env: Env, env_params: Any, prior: Prior | None, pool_form: str
) -> tuple[Bandit, Any]:
    """The learner form a grid runs in, and what its init takes.

    "dense" keeps the learner as given (per-arm [d', d'] inverses). "pooled"
    runs it in pool coordinates (bandits/pooled.py: the same learner, state
    [m, m] per arm), which needs an env with a context_pool. "auto" takes the
    pooled form where the env has a pool narrower than the augmented width
    (m < d') and the learner has a pooled form, else the dense one.

    Returns:
      (bandit, init argument): the prior for a dense learner, a pooled.Pool of
      the env's contexts and the prior for a pooled one.
    """
    if pool_form not in POOL_FORMS:
        raise ValueError(f"pool_form must be one of {POOL_FORMS}, got {pool_form!r}")
    if pool_form == "dense" or bandit.takes_index:
        return bandit, prior
    if env.context_pool is None:
        if pool_form == "pooled":
            raise ValueError("pool_form='pooled' needs an env with a context_pool")
        return bandit, prior
    contexts = np.asarray(env.context_pool(env_params), np.float32)
    form = pooled.pooled_form_of(bandit, contexts.shape[0], pool_form == "pooled")
    if form is None:
        if pool_form == "pooled":
            raise ValueError(f"{bandit.name} {dict(bandit.options)} has no pooled form")
        return bandit, prior
    return form, pooled.Pool(jnp.asarray(contexts), prior)


def run_grid(
    bandit: Bandit,
    env: Env,
    env_params: Any,
    grid: Grid,
    horizon: int,
    *,
    checkpoints: Sequence[int],
    prior: Prior | None = None,
    base_seed: int = 0,
    chunk_size: int | None = None,
    memory_budget: int | None = None,
    refresh_every: int = 256,
    refactor: bool = False,
    devices: Sequence[jax.Device] | None = None,
    resume_dir: str | os.PathLike | None = None,
    progress: bool = True,
    record: bool = False,
    share_init: bool = True,
    pool_form: str = "auto",
    start_cache: StartCache | None = None,
) -> Metrics:
    """Runs every learner of the grid; one compiled program for all chunks.

    Args:
      bandit: the learner (one structural choice).
      env, env_params: the environment.
      grid: from build_grid.
      horizon: T.
      checkpoints: 1-based rounds at which cumulative regret is reported.
      prior: optional warm start shared by every learner.
      base_seed: learner keys are fold_in(key(base_seed), seed index).
      chunk_size: learners per call (rounded up to a multiple of the device count);
        None: the largest chunk whose compiled program fits memory_budget.
      memory_budget: bytes per device that a chunk's compiled program may hold at
        its peak (memory_analysis); None: half the device memory (2 GiB on CPU).
      refresh_every: rounds between learner refreshes.
      refactor: whether the bandit stores A (affects only the first size tried).
      devices: devices to shard over (default: all of jax.devices()).
      resume_dir: folder for finished chunks; existing ones are loaded, not rerun.
      progress: show a progress bar over chunks.
      record: also return per-round actions, losses and regret ([L, T] each).
      share_init: build one initial state per distinct row where init reads
        (`start_width`) when a chunk has at most half as many distinct hyper
        rows as learners (False: every learner builds its own; the same
        results, for A/B timing).
      pool_form: "auto", "dense" or "pooled" (`choose_form`): the same learner
        in per-arm [d', d'] inverses or in the coordinates of the env's context
        pool; "auto" takes the pooled form where the pool has fewer rows than d'.
      start_cache: the shared initial states, kept across calls (one per
        algorithm over the same prior: their inits may be one program); None: a
        cache of this call's own.

    Returns:
      Metrics with a leading [L] axis, as numpy arrays.
    """
    # a field left at its scalar default becomes a [L] leaf like the others
    grid = grid._replace(hyper=bandits.broadcast_hyper(grid.hyper, len(grid.seed)))
    bandits.validate_hyper(
        **{k: np.asarray(v) for k, v in grid.hyper._asdict().items()}
    )
    dense_prior = prior
    bandit, prior = choose_form(bandit, env, env_params, prior, pool_form)
    mesh = BatchMesh(devices)
    devices, num_devices = mesh.devices, mesh.size
    num_learners = int(grid.seed.shape[0])
    budget = memory_budget or default_memory_budget(devices[0])
    run_one = make_run(
        bandit,
        env,
        horizon,
        checkpoints=checkpoints,
        refresh_every=refresh_every,
        record=record,
    )
    table = hyper_table(grid.hyper)
    cache = start_cache if start_cache is not None else StartCache()
    program_key, reads = b"", np.ones(table.shape[1], bool)
    if share_init and prior is not None:  # sets of rows that differ only where
        traced = trace_init(bandit.init, prior)  # init reads nothing: one state
        reads = init_reads(traced)
        program_key = StartCache.program_key(traced, prior, devices)
    params_dev = mesh.replicate(env_params)
    prior_dev = mesh.replicate(prior) if prior is not None else None
    programs: dict[int, ChunkProgram] = {}
    # A warm-started init factorises K [d', d'] matrices; consecutive chunks hold
    # the same grid points (seeds are contiguous), so their initial states are
    # built once and reused while the chunks' distinct rows stay the same.
    init_states = jax.jit(
        jax.vmap(bandit.init, in_axes=(0, None)), out_shardings=mesh.replicated
    )

    starts_table = init_table(table, reads)  # [L, F]: equal rows start alike

    def starts_of(distinct: Hyper) -> Any:
        rows = init_table(np.asarray(jax.device_get(distinct)).T, reads)  # [U, F]
        return cache.get(program_key, rows, lambda: init_states(distinct, prior_dev))

    def program(size: int) -> ChunkProgram:
        """The compiled program for chunks of `size` learners (memoised)."""
        if size not in programs:
            rows = chunk_rows(size, num_learners)
            max_distinct, width = 0, 1
            if share_init and prior is not None:  # without a prior, a broadcast
                max_distinct = max(len(np.unique(table[i], axis=0)) for i in rows)
                starts = max(len(np.unique(starts_table[i], axis=0)) for i in rows)
                width = start_width(max_distinct, starts)
            # the shared states are extra memory: worth it only where they are few
            share = 0 < 2 * max_distinct <= size
            width = width if share else 1
            # lowered from shapes: sizing a chunk builds none of its arguments
            shapes = chunk_shapes(mesh, size, width, params_dev, prior_dev)
            if share:  # the chunk takes the states that init_states built
                run_chunk = _chunk_runner_from_starts(run_one, base_seed)
                starts = jax.eval_shape(init_states, shapes[4], prior_dev)
                starts = jax.tree.map(
                    lambda s: jax.ShapeDtypeStruct(
                        s.shape, s.dtype, sharding=mesh.replicated
                    ),
                    starts,
                )
                shapes = (*shapes[:4], starts, shapes[5])
            else:
                run_chunk = make_chunk_runner(bandit, run_one, base_seed, False)
            lowered = jax.jit(run_chunk, out_shardings=mesh.split).lower(*shapes)
            programs[size] = ChunkProgram(lowered.compile(), rows, share, width)
        return programs[size]

    if chunk_size:
        chunk = mesh.round_up(int(chunk_size))
    else:  # the largest chunk whose compiled program fits the budget
        cpu = devices[0].platform == "cpu"
        chunk = auto_chunk_size(
            bandit,
            horizon,
            num_learners,
            num_devices,
            budget,
            refactor,
            max_chunk=CPU_MAX_CHUNK if cpu else None,
            peak_bytes=lambda size: memory.compiled_peak_bytes(program(size).compiled),
        )
    num_chunks = math.ceil(num_learners / chunk)

    tag = None
    if resume_dir is not None:
        resume_dir = pathlib.Path(resume_dir)
        tag = content_hash(
            dict(
                bandit=(bandit.name, bandit.num_arms, bandit.dim, bandit.options),
                horizon=horizon,
                checkpoints=tuple(checkpoints),
                chunk=chunk,
                base_seed=base_seed,
                refresh_every=refresh_every,
                record=record,
                hyper=grid.hyper,
                seed=grid.seed,
                params=env_params,
                prior=dense_prior,
            )
        )
    pieces = [None] * num_chunks
    order = start_order(chunk_rows(chunk, num_learners), starts_table)
    for c in _progress(order, progress, f"{bandit.name} d={bandit.dim}"):
        path = resume_dir / f"{tag}_chunk{c:05d}.npz" if tag else None
        if path is not None and verified(path):
            saved = load_npz(path)  # a field left out was None
            pieces[c] = Metrics(**{f: saved.get(f) for f in Metrics._fields})
            continue
        plan = program(chunk)
        idx = plan.rows[c]  # the last chunk is padded with copies of the last one
        args = chunk_args(mesh, grid, starts_table, idx, plan, params_dev, prior_dev)
        if plan.share:
            args = (*args[:4], starts_of(args[4]), args[5])
        out = mesh.gather(plan.compiled(*args))
        out = Metrics(*(None if a is None else np.asarray(a) for a in out))
        if path is not None:
            atomic_save_npz(
                path, **{k: v for k, v in out._asdict().items() if v is not None}
            )
            write_checksum(path)
        pieces[c] = out
    stacked = Metrics(
        *(
            None if pieces[0][i] is None else np.concatenate([p[i] for p in pieces])
            for i in range(len(Metrics._fields))
        )
    )
    return Metrics(*(None if a is None else a[:num_learners] for a in stacked))


def make_chunk_runner(
    bandit: Bandit, run_one: Callable, base_seed: int, share_init: bool = True
) -> Callable:
    """run_chunk(params, hyper [C], seed [C], prior, distinct [U], which [C]).

    A warm-started init factorises K [d', d'] matrices (about 20 GFLOP per
    learner at d = 2048). Learners of one grid point share their initial state,
    and a chunk holds few points (seeds are contiguous), so with `share_init` a
    chunk builds one state per distinct hyper row (`distinct`, from
    `distinct_rows`) and hands it to its learners by `which`. Without it every
    learner runs `bandit.init` itself (the same results); `run_grid` does so
    without a prior, where init is a broadcast of I / reg.

    Args:
      bandit: the learner.
      run_one: from `run.make_run` for this bandit.
      base_seed: learner keys are fold_in(key(base_seed), seed index).
      share_init: as above.

    Returns:
      A pure function returning Metrics with a leading [C] axis, to be jitted.
    """

    def run_chunk(params, hyper, seed, prior, distinct, which):
        keys = learner_keys(seed, base_seed)
        if not share_init:
            return jax.vmap(run_one, in_axes=(None, 0, 0, None))(
                params, hyper, keys, prior
            )
        starts = jax.vmap(bandit.init, in_axes=(0, None))(distinct, prior)
        agents = jax.tree.map(lambda s: s[which], starts)
        return jax.vmap(run_one, in_axes=(None, 0, 0, None, 0))(
            params, hyper, keys, prior, agents
        )

    return run_chunk


def _chunk_runner_from_starts(run_one: Callable, base_seed: int) -> Callable:
    """run_chunk(params, hyper [C], seed [C], prior, starts [U], which [C]).

    make_chunk_runner's shared-init form with its initial states built outside
    (vmap of bandit.init over the distinct rows): learner c starts from
    starts[which[c]].
    """

    def run_chunk(params, hyper, seed, prior, starts, which):
        keys = learner_keys(seed, base_seed)
        agents = jax.tree.map(lambda s: s[which], starts)
        return jax.vmap(run_one, in_axes=(None, 0, 0, None, 0))(
            params, hyper, keys, prior, agents
        )

    return run_chunk


def _progress(it, enabled: bool, desc: str):
    if not enabled:
        return it
    from tqdm.auto import tqdm

    return tqdm(it, desc=desc, unit="chunk", leave=False)
