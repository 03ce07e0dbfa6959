"""A synthetic OutcomeTable for tests and benchmarks of the perception stage.

This is NOT the simulation: success is drawn from the real robot's per-cell
success rates (``mjx_bite/data/real_skewer_outcomes.csv``; the robot
experiment's figures for under-ripe and ripe banana), shifted per instance by
its size, so that perception code can be exercised with realistic food,
background and action structure before (or without) running MJX physics. The
featurize command uses the simulation's table; this one only stands in for it
in tests and in ``scripts/bench_featurize.py --synthetic``.
"""

from __future__ import annotations

import csv

import numpy as np

from mjx_bite.constants import REAL_OUTCOMES as _REAL
from mjx_bite.constants import paper_figures
from mjx_bite.perception.table import ACTION_NAMES, BACKGROUNDS, OutcomeTable

# shape class (0 ellipsoid, 1 box, 2 capsule) and typical half sizes (m)
_GEOMETRY: dict[str, tuple[int, tuple[float, float, float]]] = {
    "apple": (1, (0.018, 0.012, 0.010)),
    "banana": (2, (0.018, 0.014, 0.014)),
    "banana_unripe": (2, (0.018, 0.014, 0.014)),
    "banana_ripe": (2, (0.018, 0.014, 0.014)),
    "bell_pepper": (1, (0.025, 0.010, 0.004)),
    "broccoli": (0, (0.018, 0.015, 0.014)),
    "cantaloupe": (1, (0.015, 0.013, 0.012)),
    "carrot": (2, (0.030, 0.006, 0.006)),
    "cauliflower": (0, (0.017, 0.015, 0.013)),
    "celery": (1, (0.030, 0.008, 0.005)),
    "cherry_tomato": (0, (0.012, 0.011, 0.011)),
    "grape": (0, (0.011, 0.009, 0.009)),
    "honeydew": (1, (0.016, 0.013, 0.012)),
    "kale": (0, (0.025, 0.018, 0.003)),
    "kiwi": (0, (0.016, 0.014, 0.008)),
    "lettuce": (0, (0.028, 0.020, 0.003)),
    "pineapple": (1, (0.016, 0.012, 0.010)),
    "spinach": (0, (0.024, 0.017, 0.002)),
    "strawberry": (0, (0.016, 0.013, 0.012)),
}
# robot experiment (DESIGN.md): rates per pitch VS, TV, TA, both rolls
_EXPERIMENT = paper_figures()

DEFAULT_FOODS = tuple(sorted(_GEOMETRY))


def real_rates(food_names: tuple[str, ...]) -> np.ndarray:
    """Per (food, background, action) success rates [F, 3, 6] from the real data.

    Missing roll-90 cells take the roll-0 value; a missing background takes the
    food's rate pooled over backgrounds.
    """
    counts: dict[tuple[str, str, str], list[int]] = {}
    with open(_REAL, newline="") as f:
        for row in csv.DictReader(f):
            name = f"{row['pitch']}{row['roll_deg']}"
            counts[(row["food"], row["background"], name)] = [
                int(row["successes"]),
                int(row["trials"]),
            ]
    rates = np.zeros((len(food_names), len(BACKGROUNDS), len(ACTION_NAMES)))
    for f, food in enumerate(food_names):
        for b, bg in enumerate(BACKGROUNDS):
            for a, act in enumerate(ACTION_NAMES):
                if food in _EXPERIMENT:
                    rates[f, b, a] = _EXPERIMENT[food][a // 2]
                    continue
                cells = [act, act[:-2] + "0" if act.endswith("90") else act]
                rate = np.nan
                for c in cells:
                    if (food, bg, c) in counts:
                        s, t = counts[(food, bg, c)]
                        rate = s / t
                        break
                if np.isnan(rate):
                    pooled = [
                        counts[k] for k in counts if k[0] == food and k[2] in cells
                    ]
                    if not pooled:
                        raise ValueError(f"no real outcomes for food {food!r}")
                    rate = sum(p[0] for p in pooled) / sum(p[1] for p in pooled)
                rates[f, b, a] = rate
    return rates


def synthetic_table(
    seed: int,
    food_names: tuple[str, ...] = DEFAULT_FOODS,
    instances_per_cell: int = 8,
    num_seeds: int = 8,
) -> OutcomeTable:
    """Builds a synthetic OutcomeTable with every (food, background) cell.

    Args:
      seed: seed of a local numpy Generator (no global state).
      food_names: F foods (must have geometry entries).
      instances_per_cell: instances per (food, background).
      num_seeds: S noise seeds per (instance, action).

    Returns:
      OutcomeTable with N = F * 3 * instances_per_cell rows.
    """
    unknown = [n for n in food_names if n not in _GEOMETRY]
    if unknown:
        raise ValueError(f"no synthetic geometry for food(s) {unknown}")
    rng = np.random.default_rng(seed)
    rates = real_rates(tuple(food_names))
    nf, nb, per = len(food_names), len(BACKGROUNDS), instances_per_cell
    food = np.repeat(np.arange(nf), nb * per).astype(np.int32)
    background = np.tile(np.repeat(np.arange(nb), per), nf).astype(np.int32)
    num = food.size
    shape = np.array([_GEOMETRY[food_names[f]][0] for f in food], np.int32)
    base = np.array([_GEOMETRY[food_names[f]][1] for f in food])
    scale_z = rng.normal(size=num)
    half_size = (
        base
        * np.exp(0.15 * scale_z)[:, None]
        * np.exp(0.05 * rng.normal(size=(num, 3)))
    )
    yaw = rng.uniform(-np.pi, np.pi, num)
    angle = rng.uniform(-np.pi, np.pi, num)
    radius = np.where(background == 1, 0.09, 0.05 * np.sqrt(rng.uniform(size=num)))
    xy = np.stack([np.cos(angle), np.sin(angle)], -1) * radius[:, None]
    p0 = np.clip(rates[food, background], 1e-3, 1 - 1e-3)  # [N, 6]
    # larger items hold better on vertical tines, worse under angled ones
    sign = np.array([1.0, 1.0, 1.0, 1.0, -1.0, -1.0])
    logit = np.log(p0 / (1 - p0)) + 0.8 * scale_z[:, None] * sign
    p = 1.0 / (1.0 + np.exp(-logit))
    p = np.where(rates[food, background] <= 0.0, 0.0, p)
    success = rng.uniform(size=(num, 6, num_seeds)) < p[..., None]
    shp = (num, 6, num_seeds)
    return OutcomeTable(
        success=success,
        valid=np.ones(shp, bool),
        food=food,
        background=background,
        shape=shape,
        half_size=half_size.astype(np.float32),
        yaw=yaw.astype(np.float32),
        xy=xy.astype(np.float32),
        peak_axial_force=np.zeros(shp, np.float32),
        embedded_depth=np.zeros(shp, np.float32),
        insertion_slip=np.zeros(shp, np.float32),
        haptic=np.zeros((num, 6, num_seeds, 1, 6), np.float32),
        food_names=tuple(food_names),
    )
