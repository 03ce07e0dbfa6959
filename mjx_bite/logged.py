"""Logged bandit datasets: load, validate, save, and generate from a simulator.

A logged dataset holds one row per attempt: the food, the action taken, its observed
loss, the probability the logging policy gave that action, and the context.
`mjx_bite.imputation` turns the rows into full loss vectors (DM and DR).

References:
  Gordon, Rajan, Srinivasa and Ye, "Adaptive Robot-Assisted Feeding: An Online
  Learning Framework for Acquiring Previously-Unseen Food Items" (IROS 2020).
  Dudik, Langford and Li, "Doubly Robust Policy Evaluation and Learning" (ICML 2011).
"""

from __future__ import annotations

import csv
import io
import os
import pathlib
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from mjx_bite.io import atomic_write_bytes

NUM_ARMS = 6
_SCALAR_COLUMNS = ("food", "action", "loss", "propensity")


class LoggedData(NamedTuple):
    """One logged bandit dataset of n rows (numpy arrays)."""

    food: np.ndarray  # [n] unicode food name
    action: np.ndarray  # [n] int32 in 0..K-1
    loss: np.ndarray  # [n] float32 observed loss of `action` (lower is better)
    propensity: np.ndarray  # [n] float32 in (0, 1], P(action) under the logger
    x: np.ndarray  # [n, d] float32 context (no constant-1 column)


def _first_bad(mask: np.ndarray) -> str:
    rows = np.flatnonzero(mask)
    more = f" (and {rows.size - 1} more)" if rows.size > 1 else ""
    return f"row {rows[0]}{more}"


def _as_numeric(name: str, values: np.ndarray) -> np.ndarray:
    """Converts a column to float64, naming the first entry that is not a number."""
    if values.dtype.kind in "biuf":
        return values.astype(np.float64)
    if values.dtype.kind not in "OUS":
        raise ValueError(f"column {name!r} has non-numeric dtype {values.dtype}")
    flat = values.reshape(-1).astype(str)
    out = pd.to_numeric(pd.Series(flat), errors="coerce").to_numpy(dtype=np.float64)
    # "nan"/"inf" parse as numbers; check_logged rejects them as non-finite.
    named = np.zeros(flat.shape, bool)
    cand = np.flatnonzero(np.isnan(out))
    named[cand] = np.isin(
        np.char.lower(np.char.strip(flat[cand])), ["nan", "+nan", "-nan"]
    )
    bad = np.isnan(out) & ~named
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        where = f"row {i}"
        if values.ndim == 2:
            where = f"row {i // values.shape[1]} (x{i % values.shape[1]})"
        raise ValueError(f"column {name!r} is not numeric at {where}: {flat[i]!r}")
    return out.reshape(values.shape)


def _to_float32(v: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):  # overflow becomes inf, reported by the caller
        return v.astype(np.float32)


def check_logged(data: LoggedData, num_arms: int = NUM_ARMS) -> LoggedData:
    """Validates a dataset and casts it to the documented dtypes.

    Args:
      data: arrays of any numeric dtype (or numeric strings), food of any string type.
      num_arms: K; actions must lie in 0..K-1.

    Returns:
      The same data as LoggedData with food unicode, action int32, loss, propensity
      and x float32.

    Raises:
      ValueError: naming the column (and first row) that is wrong.
    """
    food = np.asarray(data.food)
    if food.ndim != 1:
        raise ValueError(f"food must be 1-D [n], got shape {food.shape}")
    n = food.shape[0]
    if n == 0:
        raise ValueError("logged data has no rows")
    if food.dtype.kind not in "OUS":
        raise ValueError(f"food must be strings, got dtype {food.dtype}")
    food = food.astype(str)
    empty = np.char.strip(food) == ""
    if empty.any():
        raise ValueError(f"column 'food' is empty at {_first_bad(empty)}")
    cols = {}
    for name in ("action", "loss", "propensity"):
        v = np.asarray(getattr(data, name))
        if v.ndim != 1 or v.shape[0] != n:
            raise ValueError(
                f"column {name!r} has shape {v.shape}, expected [{n}] like food"
            )
        v = _as_numeric(name, v)
        if name != "action":  # stored as float32: check after the cast (overflow)
            v = _to_float32(v)
        bad = ~np.isfinite(v)
        if bad.any():
            raise ValueError(f"column {name!r} is NaN or inf at {_first_bad(bad)}")
        cols[name] = v
    x = np.asarray(data.x)
    if x.ndim != 2 or x.shape[0] != n:
        raise ValueError(f"x has shape {x.shape}, expected [{n}, d] like food")
    x = _to_float32(_as_numeric("x", x))
    if not np.isfinite(x).all():
        bad_rows = ~np.isfinite(x).all(axis=1)
        col = int(np.flatnonzero(~np.isfinite(x[np.flatnonzero(bad_rows)[0]]))[0])
        raise ValueError(f"column 'x{col}' is NaN or inf at {_first_bad(bad_rows)}")
    action = cols["action"]
    bad = action != np.round(action)
    if bad.any():
        raise ValueError(f"column 'action' is not an integer at {_first_bad(bad)}")
    bad = (action < 0) | (action > num_arms - 1)
    if bad.any():
        raise ValueError(
            f"column 'action' is outside 0..{num_arms - 1} at {_first_bad(bad)}: "
            f"{action[np.flatnonzero(bad)[0]]:g}"
        )
    p = cols["propensity"]
    bad = (p <= 0) | (p > 1)
    if bad.any():
        raise ValueError(
            f"column 'propensity' is not in (0, 1] at {_first_bad(bad)}: "
            f"{p[np.flatnonzero(bad)[0]]:g}"
        )
    return LoggedData(
        food=food,
        action=action.astype(np.int32),
        loss=cols["loss"],
        propensity=p,
        x=x,
    )


def _x_columns(columns: list[str]) -> list[str]:
    """Returns x0..x{d-1} in order, or raises if the x columns are not contiguous."""
    xs = [c for c in columns if c.startswith("x")]
    idx = []
    for c in xs:
        if not c[1:].isdigit():
            raise ValueError(f"column {c!r} is not of the form x<integer>")
        idx.append(int(c[1:]))
    if sorted(idx) != list(range(len(idx))):
        missing = [f"x{i}" for i in sorted(set(range(max(idx) + 1)) - set(idx))]
        raise ValueError(
            f"x columns must be contiguous from x0; missing {missing}"
            if missing
            else f"x columns are duplicated: {sorted(xs)}"
        )
    return [f"x{i}" for i in range(len(idx))]


def _load_csv(path: pathlib.Path) -> LoggedData:
    try:
        # Numbers parse in C; a column with a bad cell stays object dtype and
        # _as_numeric names the cell.
        df = pd.read_csv(path, dtype={"food": str}, na_filter=False)
    except pd.errors.EmptyDataError:
        raise ValueError(f"{path}: file is empty (no header)") from None
    with open(path, newline="", encoding="utf-8") as f:
        header = [c.strip() for c in next(csv.reader(f))]  # pandas renames duplicates
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise ValueError(f"{path}: duplicated columns {dup}")
    df.columns = header
    for c in _SCALAR_COLUMNS:
        if c not in df.columns:
            raise ValueError(f"{path}: missing column {c!r} (have {list(df.columns)})")
    extra = [c for c in df.columns if c not in _SCALAR_COLUMNS and c[:1] != "x"]
    if extra:
        raise ValueError(f"{path}: unexpected columns {extra}")
    xcols = _x_columns(list(df.columns))
    x = np.zeros((len(df), len(xcols)), np.float64)
    for j, c in enumerate(xcols):  # per column, so an error names x<j>
        x[:, j] = _as_numeric(c, df[c].to_numpy())
    food = df["food"].to_numpy(dtype=str)
    return LoggedData(food, *(df[c].to_numpy() for c in _SCALAR_COLUMNS[1:]), x=x)


def _load_npz(path: pathlib.Path) -> LoggedData:
    try:
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
    except ValueError as e:  # object arrays need pickle, which we refuse
        raise ValueError(f"{path}: cannot read arrays without pickle ({e})") from None
    for c in (*_SCALAR_COLUMNS, "x"):
        if c not in arrays:
            raise ValueError(f"{path}: missing array {c!r} (have {sorted(arrays)})")
    return LoggedData(*(arrays[c] for c in LoggedData._fields))


def load_logged(path: str | os.PathLike, num_arms: int = NUM_ARMS) -> LoggedData:
    """Loads and validates a logged dataset from CSV or NPZ.

    CSV columns: `food,action,loss,propensity,x0,...,x{d-1}` (d may be 0). NPZ arrays:
    food [n], action [n], loss [n], propensity [n], x [n, d].

    Args:
      path: a .csv or .npz file.
      num_arms: K; actions must lie in 0..K-1.

    Returns:
      LoggedData (see `check_logged` for dtypes).

    Raises:
      ValueError: naming the file, column and first row that is wrong.
    """
    path = pathlib.Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".csv", ".npz"):
        raise ValueError(f"{path}: expected a .csv or .npz file")
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise ValueError(f"{path}: file is empty")
    raw = _load_csv(path) if suffix == ".csv" else _load_npz(path)
    try:
        return check_logged(raw, num_arms=num_arms)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def save_logged(
    path: str | os.PathLike, data: LoggedData, num_arms: int = NUM_ARMS
) -> None:
    """Validates `data` and writes it atomically as .csv or .npz (by suffix).

    CSV floats are written as the shortest text that reads back as the same float32.
    """
    path = pathlib.Path(path)
    data = check_logged(data, num_arms=num_arms)
    suffix = path.suffix.lower()
    if suffix == ".csv":
        df = pd.concat(
            [
                pd.DataFrame({c: getattr(data, c) for c in _SCALAR_COLUMNS}),
                pd.DataFrame(data.x, columns=[f"x{j}" for j in range(data.x.shape[1])]),
            ],
            axis=1,
        )
        # float32 columns print their shortest round-tripping repr.
        payload = df.to_csv(index=False).encode("utf-8")
    elif suffix == ".npz":
        buf = io.BytesIO()
        np.savez(buf, **data._asdict())
        payload = buf.getvalue()
    else:
        raise ValueError(f"{path}: expected a .csv or .npz file")
    atomic_write_bytes(path, payload)


def _draw_row(key, mean_loss, logging_probs):
    key_action, key_loss = jax.random.split(key)
    action = jax.random.categorical(key_action, jnp.log(logging_probs))
    loss = jax.random.bernoulli(key_loss, mean_loss[action])
    return action.astype(jnp.int32), loss.astype(jnp.float32), logging_probs[action]


_draw_rows = jax.jit(jax.vmap(_draw_row))


def generate_logged(
    key: jax.Array,
    mean_loss: np.ndarray | jax.Array,
    contexts: np.ndarray | jax.Array,
    foods: np.ndarray,
    logging_probs: np.ndarray | jax.Array | None = None,
) -> LoggedData:
    """Draws a logged dataset from ground-truth expected losses.

    Row i takes action a ~ logging_probs[i] (uniform by default), observes
    loss ~ Bernoulli(mean_loss[i, a]) and records propensity logging_probs[i, a].
    Rows are given (e.g. instances drawn from an outcome table); only actions and
    outcomes are random.

    Args:
      key: typed PRNG key.
      mean_loss: [n, K] expected loss of each action in [0, 1].
      contexts: [n, d] contexts.
      foods: [n] food names.
      logging_probs: [n, K] logging policy (rows sum to 1, entries > 0 where they may
        be drawn); None for uniform 1/K.

    Returns:
      LoggedData with n rows.
    """
    mean_loss = np.asarray(mean_loss, np.float32)
    if mean_loss.ndim != 2:
        raise ValueError(f"mean_loss must be [n, K], got shape {mean_loss.shape}")
    n, k = mean_loss.shape
    if not ((mean_loss >= 0) & (mean_loss <= 1)).all():
        raise ValueError("mean_loss must lie in [0, 1] (Bernoulli losses)")
    contexts = np.asarray(contexts, np.float32)
    foods = np.asarray(foods)
    if contexts.ndim != 2 or contexts.shape[0] != n or foods.shape != (n,):
        raise ValueError(
            f"contexts {contexts.shape} and foods {foods.shape} must have n={n} rows"
        )
    if logging_probs is None:
        logging_probs = np.full((n, k), 1.0 / k, np.float32)
    logging_probs = np.asarray(logging_probs, np.float32)
    if logging_probs.shape != (n, k) or (logging_probs < 0).any():
        raise ValueError(f"logging_probs must be [n, K] = {(n, k)} and non-negative")
    if not np.allclose(logging_probs.sum(1), 1.0, atol=1e-5):
        raise ValueError("logging_probs rows must sum to 1")
    keys = jax.random.split(key, n)
    action, loss, prop = jax.device_get(_draw_rows(keys, mean_loss, logging_probs))
    return check_logged(
        LoggedData(food=foods, action=action, loss=loss, propensity=prop, x=contexts),
        num_arms=k,
    )
