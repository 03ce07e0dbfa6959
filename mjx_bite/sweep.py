"""Grid x seeds flattened into one learner axis; chunked, sharded, resumable runs.

The engine takes typed values only (a Bandit, an Env and its params, a Grid) and
never sees a ConfigDict. One structural choice (algorithm, d) compiles one program:
the learner axis is cut into chunks of a fixed size (the last one padded), each
chunk is sharded over every visible device along a 1-D mesh, and finished chunks
are saved, so an interrupted sweep resumes where it stopped.
"""

from __future__ import annotations

import itertools
import math
import os
import pathlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite import bandits
from mjx_bite.bandits import pooled
from mjx_bite.bandits.base import Bandit, Hyper, Prior
from mjx_bite.io import atomic_save_npz, content_hash, load_npz
from mjx_bite.run import Env, Metrics, make_run
from mjx_bite.sharding import BatchMesh

HYPER_FIELDS = Hyper._fields  # ("alpha", "reg", "epsilon", "gamma")


class Grid(NamedTuple):
    """A Cartesian grid of hyperparameters x seeds, flattened to L learners."""

    hyper: Hyper  # each leaf [L] float32
    seed: np.ndarray  # [L] uint32; seed s gets the same key at every grid point
    point: np.ndarray  # [L] int32 grid-point index of each learner
    points: tuple[dict[str, float | None], ...]  # per point: used values, None unused


def build_grid(
    algorithm: str,
    axes: Mapping[str, Sequence[float]],
    num_seeds: int,
    defaults: Hyper = Hyper(),
) -> Grid:
    """Cartesian product of the axes the algorithm uses, times seeds.

    Axes an algorithm ignores (alpha for egreedy, epsilon for linucb, gamma for
    the undiscounted learners) are dropped for it rather than replicated, and
    reported as None.

    Args:
      algorithm: a name in bandits.ALGORITHMS.
      axes: hyperparameter name -> values; names outside Hyper's fields are errors.
      num_seeds: S >= 1.
      defaults: values of used fields that have no axis.

    Returns:
      Grid with L = (number of points) * S learners, seed-major within a point.
    """
    unknown = sorted(set(axes) - set(HYPER_FIELDS))
    if unknown:
        raise ValueError(
            f"unknown hyperparameter axes {unknown}; known: {HYPER_FIELDS}"
        )
    if not (isinstance(num_seeds, int | np.integer) and num_seeds >= 1):
        raise ValueError(f"num_seeds must be a positive integer, got {num_seeds!r}")
    used = bandits.uses(algorithm)
    values = {}
    for name in HYPER_FIELDS:
        if name not in used:
            values[name] = (None,)
            continue
        vals = tuple(axes.get(name, (getattr(defaults, name),)))
        if not vals:
            raise ValueError(f"axis {name!r} is empty")
        values[name] = vals
    for name in used:
        bandits.validate_hyper(**{name: np.asarray(values[name], np.float64)})
    points = tuple(
        dict(zip(HYPER_FIELDS, combo, strict=True))
        for combo in itertools.product(*(values[n] for n in HYPER_FIELDS))
    )
    num_points = len(points)
    leaves = []
    for name in HYPER_FIELDS:
        col = [
            p[name] if p[name] is not None else getattr(defaults, name) for p in points
        ]
        leaves.append(jnp.asarray(np.repeat(np.asarray(col, np.float32), num_seeds)))
    return Grid(
        hyper=Hyper(*leaves),
        seed=np.tile(np.arange(num_seeds, dtype=np.uint32), num_points),
        point=np.repeat(np.arange(num_points, dtype=np.int32), num_seeds),
        points=points,
    )


def learner_keys(seed: jax.Array, base_seed: int) -> jax.Array:
    """[L] typed keys: key(base_seed) folded with each learner's seed index."""
    base = jax.random.key(base_seed)
    return jax.vmap(lambda s: jax.random.fold_in(base, s))(seed)


def state_bytes(bandit: Bandit, refactor: bool = False) -> int:
    """Bytes of one learner's state (float32): K (d'^2 (1 + refactor) + 2 d').

    dlinucb holds one more [d', d'] matrix per arm (M = V^-1 V~ V^-1) and one
    more [d'] vector (theta), plus R (2 d' + 3) for its deferred form's buffer;
    degreedy one more matrix (W) and vector (theta).

    A pooled learner (bandits/pooled.py) holds K (m^2 + 2 m) for its m pool rows.
    """
    if bandit.takes_index:
        rows = int(dict(bandit.options)["pool_size"])
        return 4 * bandit.num_arms * (rows * rows + 2 * rows)
    width = bandit.dim + 1
    # the discounted learners store M (dlinucb) or W (degreedy), and theta
    extra = int(bandit.name in ("dlinucb", "degreedy"))
    matrices = 1 + int(refactor) + extra
    total = 4 * bandit.num_arms * (width * width * matrices + (2 + extra) * width)
    options = dict(bandit.options)
    if bandit.name == "dlinucb" and options["update_form"] == "deferred":
        total += 4 * options["restore_every"] * (2 * width + 3)  # the step buffer
    return total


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


# On a CPU, chunks beyond a few hundred learners leave the caches and have been
# seen to stall XLA's thread pool; accelerators take whatever memory allows.
CPU_MAX_CHUNK = 256


def default_memory_budget(device: jax.Device) -> int:
    """Bytes one chunk may use: half the accelerator's memory, or 2 GiB on CPU."""
    try:
        stats = device.memory_stats() or {}
    except Exception:  # noqa: BLE001 - not every backend reports memory
        stats = {}
    if "bytes_limit" in stats:
        return int(stats["bytes_limit"] * 0.5)
    return 2 * 1024**3


def auto_chunk_size(
    bandit: Bandit,
    horizon: int,
    num_learners: int,
    num_devices: int,
    budget: int,
    refactor: bool = False,
    max_chunk: int | None = None,
) -> int:
    """Learners per chunk that fit `budget` bytes, a multiple of the device count.

    `max_chunk` caps the learners per device (CPU_MAX_CHUNK on a CPU).

    Each learner needs its state about three times (carry in, carry out, update
    temporaries) plus its per-round traces (4 arrays of T words).
    """
    per_learner = 3 * state_bytes(bandit, refactor) + 16 * horizon
    fit = max(1, budget // per_learner) * num_devices
    if max_chunk:
        fit = min(fit, max_chunk * num_devices)
    chunk = min(fit, _round_up(num_learners, num_devices))
    return max(num_devices, chunk - chunk % num_devices)


def _round_up(n: int, m: int) -> int:
    return -(-n // m) * m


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
        None sizes it from memory_budget and the state size.
      memory_budget: bytes per chunk; None: half the device memory (2 GiB on CPU).
      refresh_every: rounds between learner refreshes.
      refactor: whether the bandit stores A (affects only the memory estimate).
      devices: devices to shard over (default: all of jax.devices()).
      resume_dir: folder for finished chunks; existing ones are loaded, not rerun.
      progress: show a progress bar over chunks.
      record: also return per-round actions, losses and regret ([L, T] each).
      share_init: build one initial state per distinct hyper row of a chunk
        when a chunk has at most half as many distinct rows as learners (False:
        every learner builds its own; the same results, for A/B timing).
      pool_form: "auto", "dense" or "pooled" (`choose_form`): the same learner
        in per-arm [d', d'] inverses or in the coordinates of the env's context
        pool; "auto" takes the pooled form where the pool has fewer rows than d'.

    Returns:
      Metrics with a leading [L] axis, as numpy arrays.
    """
    bandits.validate_hyper(*(np.asarray(leaf) for leaf in grid.hyper))
    dense_prior = prior
    bandit, prior = choose_form(bandit, env, env_params, prior, pool_form)
    mesh = BatchMesh(devices)
    devices, num_devices = mesh.devices, mesh.size
    num_learners = int(grid.seed.shape[0])
    budget = memory_budget or default_memory_budget(devices[0])
    if chunk_size:
        chunk = mesh.round_up(int(chunk_size))
    else:
        cpu = devices[0].platform == "cpu"
        chunk = auto_chunk_size(
            bandit,
            horizon,
            num_learners,
            num_devices,
            budget,
            refactor,
            max_chunk=CPU_MAX_CHUNK if cpu else None,
        )
    num_chunks = math.ceil(num_learners / chunk)
    run_one = make_run(
        bandit,
        env,
        horizon,
        checkpoints=checkpoints,
        refresh_every=refresh_every,
        record=record,
    )

    table = hyper_table(grid.hyper)
    chunk_rows = [
        np.minimum(np.arange(c * chunk, (c + 1) * chunk), num_learners - 1)
        for c in range(num_chunks)
    ]
    max_distinct = 0
    if share_init and prior is not None:  # without a prior, init is a broadcast
        max_distinct = max(len(np.unique(table[idx], axis=0)) for idx in chunk_rows)
    # the shared states are extra memory: worth it only where they are few
    share_init = 0 < 2 * max_distinct <= chunk
    run_chunk = make_chunk_runner(bandit, run_one, base_seed, share_init)
    compiled = jax.jit(run_chunk, out_shardings=mesh.split)
    params_dev = mesh.replicate(env_params)
    prior_dev = mesh.replicate(prior) if prior is not None else None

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
                hyper=grid.hyper,
                seed=grid.seed,
                params=env_params,
                prior=dense_prior,
            )
        )
    pieces = []
    for c in _progress(range(num_chunks), progress, f"{bandit.name} d={bandit.dim}"):
        path = resume_dir / f"{tag}_chunk{c:05d}.npz" if tag else None
        if path is not None and path.exists():
            pieces.append(_metrics_from_npz(load_npz(path)))
            continue
        idx = chunk_rows[c]  # the last chunk is padded with copies of the last one
        hyper = mesh.shard(Hyper(*(np.asarray(leaf)[idx] for leaf in grid.hyper)))
        seed = mesh.shard(grid.seed[idx])
        if share_init:
            distinct, which = distinct_rows(table[idx], max_distinct)
        else:  # unused by the program; one row keeps the arguments small
            distinct, which = table[:1], np.zeros(len(idx), np.int32)
        out = mesh.gather(
            compiled(
                params_dev,
                hyper,
                seed,
                prior_dev,
                mesh.replicate(Hyper(*distinct.T)),
                mesh.shard(which),
            )
        )
        out = Metrics(*(None if a is None else np.asarray(a) for a in out))
        if path is not None:
            atomic_save_npz(
                path, **{k: v for k, v in out._asdict().items() if v is not None}
            )
        pieces.append(out)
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


def hyper_table(hyper: Hyper) -> np.ndarray:
    """[L, len(Hyper._fields)] float32: one row of hyperparameters per learner."""
    return np.stack([np.asarray(leaf, np.float32) for leaf in hyper], axis=1)


def distinct_rows(rows: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of rows [n, F], padded to `size`, and each row's index.

    Args:
      rows: [n, F].
      size: static number of rows to return (>= the distinct count), so that
        every chunk has the same shapes; the padding repeats the first row.

    Returns:
      (distinct [size, F], which [n] int32) with rows == distinct[which].
    """
    distinct, which = np.unique(rows, axis=0, return_inverse=True)
    if len(distinct) > size:
        raise ValueError(f"{len(distinct)} distinct rows exceed size {size}")
    pad = np.repeat(distinct[:1], size - len(distinct), axis=0)
    return np.concatenate([distinct, pad]), which.reshape(-1).astype(np.int32)


def _metrics_from_npz(arrays: dict[str, np.ndarray]) -> Metrics:
    return Metrics(**{f: arrays.get(f) for f in Metrics._fields})


def _progress(it, enabled: bool, desc: str):
    if not enabled:
        return it
    from tqdm.auto import tqdm

    return tqdm(it, desc=desc, unit="chunk", leave=False)
