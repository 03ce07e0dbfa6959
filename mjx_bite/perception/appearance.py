"""Per-food colour and texture table used by the renderer.

Each food has a base colour (linear RGB in [0, 1]), an instance-to-instance
colour spread, a spot layer (colour, how many of the spot slots are active, and
spot radius relative to the item) and a stripe layer (amplitude, frequency in
cycles per item length, and whether stripes run across or along the major
axis) plus fine speckle. The three banana ripeness levels share the base hue and
differ a little in tint and spotting, the way peeled under-ripe and ripe banana
pieces look alike to the robot's camera but are not identical.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# name: (base_rgb, rgb_sd, spot_rgb, spot_density, spot_radius,
#        stripe_amp, stripe_freq, stripe_across, speckle)
_FOODS: dict[str, tuple] = {
    "apple": (
        (0.93, 0.88, 0.70),
        0.04,
        (0.75, 0.15, 0.12),
        0.25,
        0.45,
        0.00,
        1.0,
        0.0,
        0.02,
    ),
    "banana": (
        (0.94, 0.88, 0.62),
        0.03,
        (0.60, 0.47, 0.25),
        0.20,
        0.20,
        0.04,
        3.0,
        1.0,
        0.02,
    ),
    "banana_unripe": (
        (0.92, 0.90, 0.64),
        0.03,
        (0.70, 0.62, 0.35),
        0.08,
        0.18,
        0.04,
        3.0,
        1.0,
        0.02,
    ),
    "banana_ripe": (
        (0.93, 0.84, 0.55),
        0.03,
        (0.50, 0.36, 0.18),
        0.45,
        0.22,
        0.04,
        3.0,
        1.0,
        0.03,
    ),
    "bell_pepper": (
        (0.72, 0.06, 0.07),
        0.05,
        (0.95, 0.55, 0.50),
        0.10,
        0.30,
        0.05,
        1.5,
        0.0,
        0.02,
    ),
    "broccoli": (
        (0.22, 0.45, 0.16),
        0.05,
        (0.12, 0.30, 0.10),
        0.70,
        0.30,
        0.00,
        1.0,
        0.0,
        0.12,
    ),
    "cantaloupe": (
        (0.96, 0.60, 0.33),
        0.04,
        (0.90, 0.75, 0.45),
        0.10,
        0.40,
        0.05,
        2.0,
        1.0,
        0.03,
    ),
    "carrot": (
        (0.95, 0.48, 0.10),
        0.04,
        (0.85, 0.40, 0.05),
        0.00,
        0.20,
        0.10,
        6.0,
        1.0,
        0.03,
    ),
    "cauliflower": (
        (0.93, 0.91, 0.80),
        0.03,
        (0.80, 0.78, 0.62),
        0.70,
        0.30,
        0.00,
        1.0,
        0.0,
        0.10,
    ),
    "celery": (
        (0.62, 0.80, 0.45),
        0.04,
        (0.80, 0.90, 0.65),
        0.00,
        0.20,
        0.12,
        5.0,
        0.0,
        0.03,
    ),
    "cherry_tomato": (
        (0.90, 0.24, 0.12),
        0.04,
        (1.00, 0.80, 0.70),
        0.20,
        0.20,
        0.00,
        1.0,
        0.0,
        0.02,
    ),
    "grape": (
        (0.45, 0.12, 0.30),
        0.05,
        (0.65, 0.35, 0.50),
        0.20,
        0.25,
        0.00,
        1.0,
        0.0,
        0.02,
    ),
    "honeydew": (
        (0.78, 0.88, 0.58),
        0.04,
        (0.90, 0.95, 0.75),
        0.10,
        0.40,
        0.04,
        2.0,
        1.0,
        0.03,
    ),
    "kale": (
        (0.14, 0.33, 0.18),
        0.04,
        (0.30, 0.50, 0.30),
        0.30,
        0.25,
        0.10,
        4.0,
        0.0,
        0.08,
    ),
    "kiwi": (
        (0.52, 0.70, 0.20),
        0.04,
        (0.08, 0.06, 0.04),
        0.80,
        0.10,
        0.03,
        2.0,
        1.0,
        0.04,
    ),
    "lettuce": (
        (0.62, 0.85, 0.40),
        0.05,
        (0.85, 0.95, 0.70),
        0.20,
        0.30,
        0.12,
        3.0,
        0.0,
        0.04,
    ),
    "pineapple": (
        (0.98, 0.85, 0.32),
        0.04,
        (0.90, 0.70, 0.20),
        0.10,
        0.25,
        0.10,
        7.0,
        0.0,
        0.04,
    ),
    "spinach": (
        (0.10, 0.38, 0.10),
        0.04,
        (0.20, 0.50, 0.20),
        0.10,
        0.30,
        0.06,
        3.0,
        0.0,
        0.03,
    ),
    "strawberry": (
        (0.85, 0.08, 0.14),
        0.05,
        (0.95, 0.85, 0.30),
        0.80,
        0.08,
        0.00,
        1.0,
        0.0,
        0.03,
    ),
}

FOOD_NAMES = tuple(sorted(_FOODS))


class Appearance(NamedTuple):
    """Appearance parameters, one row per food (F foods, in the table's order)."""

    base_rgb: np.ndarray  # [F, 3] float32 in [0, 1]
    rgb_sd: np.ndarray  # [F] float32, per-instance colour spread
    spot_rgb: np.ndarray  # [F, 3] float32
    spot_density: np.ndarray  # [F] float32, probability a spot slot is active
    spot_radius: np.ndarray  # [F] float32, relative to the item's half sizes
    stripe_amp: np.ndarray  # [F] float32, brightness modulation amplitude
    stripe_freq: np.ndarray  # [F] float32, cycles per item length
    stripe_across: np.ndarray  # [F] float32, 1: varies along the major axis
    speckle: np.ndarray  # [F] float32, fine per-pixel texture amplitude


def appearance_table(food_names: tuple[str, ...]) -> Appearance:
    """Builds the appearance rows for ``food_names``, in that order.

    Args:
      food_names: F food names (those of an OutcomeTable).

    Returns:
      An Appearance of [F]-leading float32 arrays.

    Raises:
      ValueError: a name has no appearance entry.
    """
    unknown = [n for n in food_names if n not in _FOODS]
    if unknown:
        raise ValueError(
            f"no appearance for food(s) {unknown}; known foods: {FOOD_NAMES}"
        )
    rows = [_FOODS[n] for n in food_names]
    cols = list(zip(*rows))
    return Appearance(*(np.asarray(c, np.float32) for c in cols))
