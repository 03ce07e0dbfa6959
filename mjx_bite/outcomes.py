"""Batched skewer rollouts -> OutcomeTable (instances x actions x seeds), cached.

Every (instance, action, seed) triple is one attempt. The triples are
flattened, padded to a multiple of a FIXED chunk size and run chunk by chunk
through ONE compiled ``jit(vmap(attempt))`` program, so the result does not
depend on the chunk size and nothing recompiles between chunks. The noise key
of (instance i, seed s) is the same for all six actions (common random
numbers), so action comparisons are paired.
"""

from __future__ import annotations

import concurrent.futures
import pathlib
import threading
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.constants import ACTION_NAMES, BACKGROUNDS
from mjx_bite.io import atomic_save_npz, load_npz, verified, write_checksum
from mjx_bite.outcome_table import (
    ARRAY_FIELDS,
    CSV_COLUMNS,
    OPTIONAL_FIELDS,
    OutcomeTable,
    csv_rows,
    load_table,
    save_table,
    success_rate,
    write_csv,
)
from mjx_bite.sharding import BatchMesh
from mjx_bite.sim.randomize import Instances
from mjx_bite.sim.skewer import NUM_HAPTIC

__all__ = [
    "ACTION_NAMES",
    "BACKGROUNDS",
    "CSV_COLUMNS",
    "OutcomeTable",
    "csv_rows",
    "device_chunk_size",
    "load_table",
    "save_table",
    "simulate",
    "success_rate",
    "write_csv",
]


# Most rollouts one CPU device runs per call. With this model XLA's CPU runtime
# stalls at 512 and more (every thread idle, no progress for minutes; 256 runs),
# so on a CPU a larger chunk size runs as several calls of this size. Results do
# not depend on the chunk size, so the cap changes nothing but the call count.
CPU_MAX_ROLLOUTS = 256


def device_chunk_size(chunk_size: int, mesh: BatchMesh) -> int:
    """Rollouts per call that `simulate` runs for a requested chunk_size.

    A multiple of the mesh's device count and, when every device is a CPU, at
    most CPU_MAX_ROLLOUTS per device.
    """
    chunk = mesh.round_up(chunk_size)
    if all(d.platform == "cpu" for d in mesh.devices):
        chunk = min(chunk, CPU_MAX_ROLLOUTS * mesh.size)
    return chunk


def rollout_keys(key: jax.Array, instance: np.ndarray, seed: np.ndarray) -> jax.Array:
    """Noise key of each (instance, seed) pair: fold_in(fold_in(key, i), s)."""
    inst = jnp.asarray(instance, jnp.int32)
    sd = jnp.asarray(seed, jnp.int32)
    return jax.vmap(lambda i, s: jax.random.fold_in(jax.random.fold_in(key, i), s))(
        inst, sd
    )


def make_runner(attempt: Callable) -> Callable:
    """jit(vmap(attempt)) over (key, instance, action): the one compiled program."""
    return jax.jit(jax.vmap(attempt))


def simulate(
    key: jax.Array,
    runner: Callable,
    instances: Instances,
    food_names: tuple[str, ...],
    num_seeds: int,
    chunk_size: int,
    progress: Callable[[int], None] | None = None,
    chunk_dir: pathlib.Path | None = None,
    instance_ids: np.ndarray | None = None,
    devices: Sequence[jax.Device] | None = None,
) -> OutcomeTable:
    """Runs every (instance, action, seed) attempt and builds the OutcomeTable.

    Each chunk's rollout axis is sharded over every visible device (a 1-D mesh;
    chunk_size is rounded up to a multiple of the device count), and results are
    gathered once per chunk; one device runs the same code unchanged.

    Args:
      key: PRNG key of the execution noise.
      runner: make_runner(attempt) (compiled once per chunk shape).
      instances: Instances with leading axis N.
      food_names: names for instances.food.
      num_seeds: S noise seeds per (instance, action).
      chunk_size: fixed batch size of one call (rounded up to the device
        count; on CPU at most CPU_MAX_ROLLOUTS per device, see device_chunk_size).
      progress: called with the number of chunks finished after each chunk.
      chunk_dir: if given, finished chunks are saved there and reused on rerun
        (resume after an interruption).
      instance_ids: [N] row numbers of these instances in a larger table (their
        noise keys); default 0..N-1.
      devices: devices to shard each chunk over (default: all).

    Returns:
      The OutcomeTable.
    """
    n = int(instances.food.shape[0])
    if n == 0 or num_seeds < 1 or chunk_size < 1:
        raise ValueError(
            f"need instances, num_seeds >= 1, chunk_size >= 1 (got {n}, "
            f"{num_seeds}, {chunk_size})"
        )
    mesh = BatchMesh(devices)
    chunk_size = device_chunk_size(chunk_size, mesh)
    inst_idx, act, seed = (
        a.ravel()
        for a in np.meshgrid(
            np.arange(n), np.arange(6), np.arange(num_seeds), indexing="ij"
        )
    )
    total = inst_idx.size
    num_chunks = -(-total // chunk_size)
    pad = num_chunks * chunk_size - total
    inst_idx = np.concatenate([inst_idx, np.zeros(pad, inst_idx.dtype)])
    act = np.concatenate([act, np.zeros(pad, act.dtype)]).astype(np.int32)
    seed = np.concatenate([seed, np.zeros(pad, seed.dtype)])
    host = jax.tree.map(np.asarray, instances)
    parts = []
    for c in range(num_chunks):
        sl = slice(c * chunk_size, (c + 1) * chunk_size)
        path = (
            None
            if chunk_dir is None
            else pathlib.Path(chunk_dir) / f"chunk{c:05d}_of{chunk_size}.npz"
        )
        if path is not None and verified(path):
            parts.append(load_npz(path))
        else:
            batch = jax.tree.map(lambda x, s=sl: x[inst_idx[s]], host)
            ids = inst_idx[sl] if instance_ids is None else instance_ids[inst_idx[sl]]
            keys = rollout_keys(key, ids, seed[sl])
            out = mesh.gather(runner(*mesh.shard((keys, batch, jnp.asarray(act[sl])))))
            part = {k: np.asarray(v) for k, v in out._asdict().items() if v is not None}
            if path is not None:
                atomic_save_npz(path, **part)
                write_checksum(path)
            parts.append(part)
        if progress is not None:
            progress(c + 1)
    flat = {k: np.concatenate([p[k] for p in parts])[:total] for k in parts[0]}

    def grid(x):
        return x.reshape((n, 6, num_seeds) + x.shape[1:])

    return OutcomeTable(
        success=grid(flat["success"]).astype(bool),
        valid=grid(flat["valid"]).astype(bool),
        food=host.food.astype(np.int32),
        background=host.background.astype(np.int32),
        shape=host.shape.astype(np.int32),
        half_size=host.half_size.astype(np.float32),
        yaw=host.yaw.astype(np.float32),
        xy=host.xy.astype(np.float32),
        peak_axial_force=grid(flat["peak_axial_force"]).astype(np.float32),
        embedded_depth=grid(flat["embedded_depth"]).astype(np.float32),
        insertion_slip=grid(flat["insertion_slip"]).astype(np.float32),
        haptic=grid(flat["haptic"])
        .astype(np.float32)
        .reshape(n, 6, num_seeds, NUM_HAPTIC, 6),
        food_names=tuple(food_names),
        tripped=grid(flat["tripped"]).astype(bool) if "tripped" in flat else None,
    )


class TableSpec(NamedTuple):
    """Everything that determines an OutcomeTable (besides the food library)."""

    scene: object  # sim.scene.SceneSpec
    foods: tuple[str, ...]
    backgrounds: tuple[str, ...] = BACKGROUNDS
    num_instances: int = 2  # per food and background
    num_seeds: int = 1  # noise seeds per instance and action
    seed: int = 0
    # run each shape class through its own single-class scene (faster per step,
    # one compile per class); outcomes can differ from the mixed scene only by
    # floating-point round-off in the solver
    split_shapes: bool = False


def missing_shapes(scene, instances: Instances) -> list[int]:
    """Shape classes the instances use that the SceneSpec has no geom for."""
    return sorted(set(np.asarray(instances.shape).tolist()) - set(scene.shapes))


def map_groups(fn: Callable, groups: Sequence) -> list:
    """[fn(g) for g in groups] for groups of rows run by separate programs.

    The groups are independent (each row keeps its own noise key), so results do
    not depend on their order. On a CPU they run side by side in threads: one
    program's compile and its vmapped steps keep little more than one core busy.
    """
    workers = len(groups) if jax.default_backend() == "cpu" else 1
    with concurrent.futures.ThreadPoolExecutor(max(1, workers)) as pool:
        return list(pool.map(fn, groups))


def table_noise_key(spec: TableSpec) -> jax.Array:
    """Root of the table's execution noise: row i, seed s uses
    fold_in(fold_in(root, i), s) (see rollout_keys)."""
    return jax.random.fold_in(jax.random.key(spec.seed), 1)


def table_instances(
    spec: TableSpec, library: dict
) -> tuple[Instances, tuple[str, ...]]:
    """The instances behind the rows of the table of `spec` (for a live environment).

    Row order is food-major, then background, then instance number; the
    execution-noise key of (row i, seed s) is
    fold_in(fold_in(fold_in(key(spec.seed), 1), i), s).

    Returns:
      (Instances with leading axis len(foods) * len(backgrounds) * num_instances,
       food names indexed by Instances.food).
    """
    from mjx_bite.sim import foods as foods_lib
    from mjx_bite.sim import randomize

    lib = {f: library[f] for f in spec.foods}
    table_np = foods_lib.food_table(lib)
    f_idx, b_idx = randomize.grid_indices(
        len(spec.foods), len(spec.backgrounds), spec.num_instances
    )
    b_idx = np.array([BACKGROUNDS.index(spec.backgrounds[b]) for b in b_idx], np.int32)
    key = jax.random.fold_in(jax.random.key(spec.seed), 0)
    return randomize.sample_instances(key, table_np, f_idx, b_idx), table_np.names


def _keyed_spec(spec: TableSpec):
    """The spec as the cache key sees it: the physics backend joins the key only
    when it is not the default, so JAX tables keep the keys they had before the
    backend was a setting."""
    scene = spec.scene
    if scene.backend != "jax":
        return spec
    return spec._replace(
        scene=tuple(v for k, v in scene._asdict().items() if k != "backend")
    )


def build_table(
    spec: TableSpec,
    library: dict,
    sim_params,
    chunk_size: int,
    cache_dir: pathlib.Path | None = None,
    progress_factory: Callable[[int], Callable[[int], None]] | None = None,
) -> tuple[OutcomeTable, str, bool]:
    """Samples instances, runs all attempts (or loads them from the cache).

    Args:
      spec: scene, foods, backgrounds, counts and seed.
      library: name -> FoodSpec (must hold every food of spec.foods).
      sim_params: skewer.SimParams.
      chunk_size: fixed batch size per device call (does not change results).
      cache_dir: cache root; None disables caching.
      progress_factory: called with the number of chunks, returns a callback.

    Returns:
      (table, cache key, cache hit).
    """
    from mjx_bite.io import content_hash
    from mjx_bite.sim import scene as scene_lib
    from mjx_bite.sim import skewer

    unknown = [f for f in spec.foods if f not in library]
    if unknown:
        raise ValueError(f"foods not in the library: {unknown}")
    bad = [b for b in spec.backgrounds if b not in BACKGROUNDS]
    if bad:
        raise ValueError(f"unknown backgrounds {bad}; expected {BACKGROUNDS}")
    if spec.num_instances < 1 or spec.num_seeds < 1:
        raise ValueError("num_instances and num_seeds must be >= 1")
    lib = {f: library[f] for f in spec.foods}
    content = {
        "kind": "outcome_table",
        "spec": _keyed_spec(spec),
        "foods": lib,
        # every field of SimParams, whatever it holds, with the episode length
        # resolved (None: the controller's), so equal attempts share one key
        "params": sim_params._replace(episode_time=skewer.episode_length(sim_params)),
        # the scene itself and the revision of the tine/rollout/sampling code
        "xml": scene_lib.build_xml(spec.scene),
        "model_revision": skewer.MODEL_REVISION,
    }
    digest = content_hash(content)
    path = None
    if cache_dir is not None:
        path = pathlib.Path(cache_dir) / "outcomes" / f"table_{digest}.npz"
        if verified(path):
            return load_table(path), digest, True
    instances, names = table_instances(spec, library)
    f_idx = np.asarray(instances.food)
    if spec.split_shapes:
        groups = [
            (np.nonzero(np.asarray(instances.shape) == c)[0], (int(c),))
            for c in np.unique(np.asarray(instances.shape))
        ]
    else:
        missing = missing_shapes(spec.scene, instances)
        if missing:
            raise ValueError(
                f"scene carries shape classes {spec.scene.shapes} but the foods need "
                f"{sorted(missing)}; use all classes or split_shapes=True"
            )
        groups = [(np.arange(f_idx.size), tuple(spec.scene.shapes))]
    per_call = device_chunk_size(chunk_size, BatchMesh())  # what simulate runs
    sizes = [-(-rows.size * 6 * spec.num_seeds // per_call) for rows, _ in groups]
    progress = progress_factory(sum(sizes)) if progress_factory else None
    key = table_noise_key(spec)
    lock, finished = threading.Lock(), [0]

    def tick(_):
        if progress is not None:
            with lock:  # chunks of every group count towards one bar
                finished[0] += 1
                progress(finished[0])

    def run_group(group):
        rows, shapes = group
        scn = scene_lib.make_scene(spec.scene._replace(shapes=shapes), per_call)
        runner = make_runner(skewer.make_attempt(scn, sim_params, food_names=names))
        sub = jax.tree.map(lambda x: np.asarray(x)[rows], instances)
        chunk_dir = None
        if path is not None:
            tag = "".join(map(str, shapes))
            chunk_dir = path.with_suffix(f".chunks{chunk_size}_{tag}")
        table = simulate(
            key, runner, sub, names, spec.num_seeds, chunk_size, tick, chunk_dir,
            instance_ids=rows,
        )  # fmt: skip
        return rows, table, chunk_dir

    parts = map_groups(run_group, groups)
    table = _merge([(rows, t) for rows, t, _ in parts], f_idx.size)
    if path is not None:
        save_table(path, table)
        write_checksum(path)
        for _, _, chunk_dir in parts:
            for p in sorted(chunk_dir.glob("chunk*")):  # with checksums
                p.unlink()
            chunk_dir.rmdir()
    return table, digest, False


def _merge(parts: list[tuple[np.ndarray, OutcomeTable]], n: int) -> OutcomeTable:
    """Scatters the rows of per-group tables back into one table of n rows."""
    first = parts[0][1]
    if len(parts) == 1 and np.array_equal(parts[0][0], np.arange(n)):
        return first
    out = {}
    for field in ARRAY_FIELDS + OPTIONAL_FIELDS:
        ref = getattr(first, field)
        if ref is None:  # a field this kind of table does not have
            continue
        arr = np.zeros((n,) + ref.shape[1:], ref.dtype)
        for rows, t in parts:
            arr[rows] = getattr(t, field)
        out[field] = arr
    return OutcomeTable(food_names=first.food_names, **out)
