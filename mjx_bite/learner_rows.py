"""Per-learner hyperparameter rows: one table row per learner, a chunk's distinct rows.

A chunk of learners builds one initial state per distinct row (sweep.run_grid's
shared init): numpy helpers on the host, outside the traced code, which fields
an init reads (so rows that differ only elsewhere share a state) and the cache
that keeps one set of initial states while it repeats.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.bandits.base import Hyper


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


def start_width(num_rows: int, num_starts: int) -> int:
    """How many initial states a chunk builds in one batch.

    A chunk needs one state per distinct row where init reads (num_starts),
    which may be fewer than its distinct hyper rows (num_rows). XLA's batch of
    one factorisation is not bitwise a batch of several (the batch axis is
    dropped and another kernel runs), while batches of two or more agree bit
    for bit with each other on the CPU backend (tests/test_sweep.py), so a
    chunk of several hyper rows builds at least two states: its learners keep
    the bits of one state per hyper row, at the cost of num_starts (not
    num_rows) factorisation sets.

    Args:
      num_rows: distinct hyper rows of the fullest chunk.
      num_starts: distinct rows where init reads, of the fullest chunk.

    Returns:
      The batch of initial states (padded with repeats where needed).
    """
    return num_starts if num_rows <= 1 else max(2, num_starts)


class TracedInit(NamedTuple):
    """A learner's init traced from shapes (`trace_init`)."""

    closed: Any  # ClosedJaxpr: first the Hyper fields, then init_arg's leaves
    out: Any  # the state's pytree of jax.ShapeDtypeStruct


def trace_init(init: Callable[..., Any], init_arg: Any) -> TracedInit:
    """init(hyper, init_arg) traced from shapes; no arithmetic runs."""
    fields = [jax.ShapeDtypeStruct((), jnp.float32)] * len(Hyper._fields)
    arg = jax.tree.map(lambda a: jax.ShapeDtypeStruct(a.shape, a.dtype), init_arg)

    def traced(hp, a):
        return init(Hyper(*hp), a)

    closed, out = jax.make_jaxpr(traced, return_shape=True)(fields, arg)
    return TracedInit(closed, out)


def init_reads(traced: TracedInit) -> np.ndarray:
    """[len(Hyper._fields)] bool: the Hyper fields a traced init (`trace_init`) reads.

    A field that no operation of init's program consumes cannot change its
    result, so learners that differ only there start from the same state
    (LinUCB's alpha, epsilon-greedy's epsilon: a warm start's init reads reg
    and strength alone).
    """
    jaxpr = traced.closed.jaxpr
    used = {id(v) for eqn in jaxpr.eqns for v in eqn.invars}
    used |= {id(v) for v in jaxpr.outvars}
    return np.asarray([id(v) in used for v in jaxpr.invars[: len(Hyper._fields)]])


def init_table(table: np.ndarray, reads: np.ndarray) -> np.ndarray:
    """table [L, F] with the columns init does not read (`init_reads`) zeroed."""
    return np.where(np.asarray(reads, bool)[None, :], table, 0.0).astype(table.dtype)


class StartCache:
    """The initial states of one set of distinct rows, reused while they repeat.

    A warm-started init factorises K [d', d'] matrices, so a grid whose chunks
    (or whose algorithms: `protocol.run_protocol` runs one grid per algorithm)
    start from the same states builds them once. An entry is keyed by what
    fixes the states bit for bit (`program_key`: the traced init program, its
    argument's content, the devices) and the rows [U, F] where init reads them
    (`init_table`). U stays in the key: XLA's batch of U factorisations is not
    bitwise U single ones, so only sets of as many rows share. One entry at a
    time: dense states are large.
    """

    def __init__(self) -> None:
        self._key: bytes | None = None
        self._states: Any = None

    @staticmethod
    def program_key(traced: TracedInit, init_arg: Any, devices: Any) -> bytes:
        """Digest of a traced init (`trace_init`), its argument and the devices.

        The program and the state's pytree type (two learners' inits may trace
        alike yet return different NamedTuples) with every constant and input.
        """
        digest = hashlib.blake2b(str(traced.closed.jaxpr).encode())
        digest.update(str(jax.tree.structure(traced.out)).encode())
        digest.update(repr([(d.platform, d.id) for d in devices]).encode())
        for leaf in [*traced.closed.consts, *jax.tree.leaves(init_arg)]:
            array = np.asarray(jax.device_get(leaf))
            digest.update(f"{array.dtype}{array.shape}".encode())
            digest.update(np.ascontiguousarray(array).tobytes())
        return digest.digest()

    def get(self, program_key: bytes, rows: np.ndarray, build: Callable) -> Any:
        """The states of rows [U, F] under program_key; build() makes them anew."""
        rows = np.ascontiguousarray(rows, np.float32)
        key = program_key + repr(rows.shape).encode() + rows.tobytes()
        if key != self._key:
            self._key, self._states = None, None  # free the old set first
            self._states, self._key = build(), key
        return self._states
