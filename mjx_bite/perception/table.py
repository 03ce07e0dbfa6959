"""Outcome-table types used by perception (re-exported from mjx_bite.outcomes).

The simulation owns ``OutcomeTable``; this module only re-exports it so the
perception code has one import site. While ``mjx_bite.outcomes`` is being
written a field-for-field placeholder stands in (see docs/interfaces).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

try:  # the simulation's module, once it exists
    from mjx_bite.outcomes import (  # noqa: F401
        ACTION_NAMES,
        BACKGROUNDS,
        OutcomeTable,
        success_rate,
    )
except ImportError:  # placeholder with exactly the agreed fields
    BACKGROUNDS = ("isolated", "wall", "lettuce")
    ACTION_NAMES = ("VS0", "VS90", "TV0", "TV90", "TA0", "TA90")

    class OutcomeTable(NamedTuple):
        """Per-instance skewering outcomes (N instances, S noise seeds)."""

        success: np.ndarray  # [N, 6, S] bool
        valid: np.ndarray  # [N, 6, S] bool
        food: np.ndarray  # [N] int32 index into food_names
        background: np.ndarray  # [N] int32 index into BACKGROUNDS
        shape: np.ndarray  # [N] int32: 0 ellipsoid, 1 box, 2 capsule
        half_size: np.ndarray  # [N, 3] float32 m, axis 0 = major axis
        yaw: np.ndarray  # [N] float32 rad
        xy: np.ndarray  # [N, 2] float32 m
        peak_axial_force: np.ndarray  # [N, 6, S] float32
        embedded_depth: np.ndarray  # [N, 6, S] float32
        insertion_slip: np.ndarray  # [N, 6, S] float32
        haptic: np.ndarray  # [N, 6, S, 64, 6] float32
        food_names: tuple[str, ...]

    def success_rate(table: OutcomeTable) -> np.ndarray:
        """Success rate per instance and action over valid seeds, [N, 6] float."""
        valid = np.asarray(table.valid, bool)
        hits = np.sum(np.asarray(table.success, bool) & valid, axis=-1)
        return hits / np.maximum(np.sum(valid, axis=-1), 1)


NUM_ACTIONS = len(ACTION_NAMES)
