"""A grid's chunks: their learner rows, the order they run in, their arguments.

sweep.run_grid cuts the learner axis into chunks of one size (the last padded)
and runs one compiled program over them; these host-side helpers give each
chunk's rows, the arguments of its program (and their shapes, to lower it from
shapes alone), and an order in which chunks that start alike run together.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.bandits.base import Hyper
from mjx_bite.grid import HYPER_FIELDS, Grid
from mjx_bite.learner_rows import distinct_rows
from mjx_bite.sharding import BatchMesh


class ChunkProgram(NamedTuple):
    """A compiled chunk program and what its chunks take."""

    compiled: Any  # jax.stages.Compiled for chunks of len(rows[0]) learners
    rows: list  # per chunk, [C] int learner rows (the last padded with repeats)
    share: bool  # one initial state per distinct start row (make_chunk_runner)
    width: int  # initial states a chunk builds (start_width)


def chunk_rows(size: int, num_learners: int) -> list[np.ndarray]:
    """Learner rows of each chunk of `size`; the last repeats the last learner."""
    return [
        np.minimum(np.arange(c * size, (c + 1) * size), num_learners - 1)
        for c in range(math.ceil(num_learners / size))
    ]


def chunk_args(
    mesh: BatchMesh,
    grid: Grid,
    table: np.ndarray,
    idx: np.ndarray,
    plan: ChunkProgram,
    params_dev: Any,
    prior_dev: Any,
) -> tuple:
    """The arguments of a chunk program (make_chunk_runner) for learner rows idx."""
    hyper = mesh.shard(Hyper(*(np.asarray(leaf)[idx] for leaf in grid.hyper)))
    if plan.share:  # table: the rows where init reads (init_table)
        distinct, which = distinct_rows(table[idx], plan.width)
    else:  # unused by the program; one row keeps the arguments small
        distinct, which = table[:1], np.zeros(len(idx), np.int32)
    return (
        params_dev,
        hyper,
        mesh.shard(grid.seed[idx]),
        prior_dev,
        mesh.replicate(Hyper(*distinct.T)),
        mesh.shard(which),
    )


def chunk_shapes(
    mesh: BatchMesh, size: int, width: int, params_dev: Any, prior_dev: Any
) -> tuple:
    """What `chunk_args` returns for chunks of `size`, as shapes and shardings."""

    def shape(n: int, dtype: Any, sharding: Any) -> jax.ShapeDtypeStruct:
        return jax.ShapeDtypeStruct((n,), dtype, sharding=sharding)

    hyper = Hyper(*[shape(size, jnp.float32, mesh.split)] * len(HYPER_FIELDS))
    distinct = Hyper(*[shape(width, jnp.float32, mesh.replicated)] * len(HYPER_FIELDS))
    seed, which = (
        shape(size, jnp.uint32, mesh.split),
        shape(size, jnp.int32, mesh.split),
    )
    return params_dev, hyper, seed, prior_dev, distinct, which


def start_order(rows: list[np.ndarray], starts_table: np.ndarray) -> list[int]:
    """Chunk indices, those whose distinct start rows are the same set together.

    The start cache (learner_rows.StartCache) keeps one set of initial states,
    and each chunk's results stay its own whatever runs before it, so running
    chunks grouped by their start rows builds each set once: on a CPU, where a
    chunk often holds one grid point, a LinUCB grid of alpha x reg then builds
    one set per reg instead of one per point. Stable: chunks of one set keep
    their order.

    Args:
      rows: per chunk, [C] int learner rows (chunk_rows).
      starts_table: [L, F] rows where init reads (learner_rows.init_table).

    Returns:
      A permutation of range(len(rows)).
    """
    keys = [np.unique(starts_table[r], axis=0).tobytes() for r in rows]
    return sorted(range(len(rows)), key=keys.__getitem__)
