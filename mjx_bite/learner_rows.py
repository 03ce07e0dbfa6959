"""Per-learner hyperparameter rows: one table row per learner, a chunk's distinct rows.

A chunk of learners builds one initial state per distinct row (sweep.run_grid's
shared init), so these are numpy helpers on the host, outside the traced code.
"""

from __future__ import annotations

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
