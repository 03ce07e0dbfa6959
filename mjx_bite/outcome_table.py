"""The OutcomeTable (instances x actions x seeds) and its files: npz and CSV.

The CSV, ``skewer_outcomes.csv``, has exactly the schema of the real robot
data file (one row per food, background, pitch and roll cell), so simulated
and real outcomes load with the same code.
"""

from __future__ import annotations

import io
import pathlib
from typing import NamedTuple

import numpy as np

from mjx_bite.constants import BACKGROUNDS, PITCHES
from mjx_bite.io import atomic_save_npz, atomic_write_text, load_npz

CSV_COLUMNS = ("food", "background", "pitch", "roll_deg", "trials", "successes")
ARRAY_FIELDS = (
    "success",
    "valid",
    "food",
    "background",
    "shape",
    "half_size",
    "yaw",
    "xy",
    "peak_axial_force",
    "embedded_depth",
    "insertion_slip",
    "haptic",
)
# fields only some tables have (None where a table has not): saved when present
OPTIONAL_FIELDS = ("tripped",)


class OutcomeTable(NamedTuple):
    """Simulated outcomes (numpy; N instances, 6 actions, S noise seeds)."""

    success: np.ndarray  # [N, 6, S] bool
    valid: np.ndarray  # [N, 6, S] bool, False where the rollout produced NaN
    food: np.ndarray  # [N] int32 index into food_names
    background: np.ndarray  # [N] int32 index into BACKGROUNDS
    shape: np.ndarray  # [N] int32 shape class: 0 ellipsoid, 1 box, 2 capsule
    half_size: np.ndarray  # [N, 3] float32 metres, axis 0 = major axis
    yaw: np.ndarray  # [N] float32 rad, major-axis direction on the plate
    xy: np.ndarray  # [N, 2] float32 metres, item centre on the plate
    peak_axial_force: np.ndarray  # [N, 6, S] float32 N
    embedded_depth: np.ndarray  # [N, 6, S] float32 m (max embedded tine length)
    insertion_slip: np.ndarray  # [N, 6, S] float32 m
    haptic: np.ndarray  # [N, 6, S, 64, 6] float32 fork force/torque, 64 samples
    food_names: tuple[str, ...]
    # [N, 6, S] bool, the until-touch controller's insertion ended on its
    # force/torque threshold (all False under the position insertion); None
    # in a table saved before the field existed
    tripped: np.ndarray | None = None


def success_rate(table: OutcomeTable) -> np.ndarray:
    """Mean success over valid seeds, [N, 6] float (NaN where no seed is valid)."""
    n = table.valid.sum(-1)
    hits = (table.success & table.valid).sum(-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, hits / np.maximum(n, 1), np.nan)


def save_table(path: pathlib.Path, table: OutcomeTable) -> pathlib.Path:
    """Saves the table as one npz (atomic)."""
    arrays = {k: getattr(table, k) for k in ARRAY_FIELDS}
    arrays |= {k: v for k in OPTIONAL_FIELDS if (v := getattr(table, k)) is not None}
    return atomic_save_npz(path, food_names=np.array(table.food_names), **arrays)


def load_table(path: pathlib.Path) -> OutcomeTable:
    """Loads a table written by save_table."""
    raw = load_npz(path)
    return OutcomeTable(
        food_names=tuple(str(x) for x in raw["food_names"]),
        **{k: raw[k] for k in ARRAY_FIELDS},
        **{k: raw[k] for k in OPTIONAL_FIELDS if k in raw},
    )


def csv_rows(table: OutcomeTable) -> list[tuple]:
    """One row per simulated (food, background, pitch, roll) cell (real-file schema).

    NaN rollouts are left out of `trials`.
    """
    rows = []
    ok = table.success & table.valid
    for f, name in enumerate(table.food_names):
        for b, bg in enumerate(BACKGROUNDS):
            sel = (table.food == f) & (table.background == b)
            if not sel.any():
                continue
            for a in range(6):
                trials = int(table.valid[sel, a].sum())
                successes = int(ok[sel, a].sum())
                rows.append(
                    (name, bg, PITCHES[a // 2], 90 * (a % 2), trials, successes)
                )
    return rows


def csv_text(table: OutcomeTable) -> str:
    """skewer_outcomes.csv content."""
    buf = io.StringIO()
    buf.write(",".join(CSV_COLUMNS) + "\n")
    for row in csv_rows(table):
        buf.write(",".join(str(x) for x in row) + "\n")
    return buf.getvalue()


def write_csv(path: pathlib.Path, table: OutcomeTable) -> pathlib.Path:
    """Writes skewer_outcomes.csv atomically."""
    return atomic_write_text(path, csv_text(table))
