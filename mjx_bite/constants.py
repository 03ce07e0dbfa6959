"""Names and figures shared across the package: one home, no MuJoCo import.

Action index = 2 * pitch + roll (DESIGN.md): pitch VS, TV, TA; roll 0 or 90
degrees relative to the food's major axis.
"""

from __future__ import annotations

import csv
import functools
import pathlib
from importlib import metadata

PITCHES = ("VS", "TV", "TA")
ROLLS_DEG = (0, 90)
ACTION_NAMES = tuple(f"{p}{r}" for p in PITCHES for r in ROLLS_DEG)
NUM_ACTIONS = len(ACTION_NAMES)  # 6
TA_ACTIONS = (4, 5)  # TA0, TA90
BACKGROUNDS = ("isolated", "wall", "lettuce")
DATA_DIR = pathlib.Path(__file__).resolve().parent / "data"
REAL_OUTCOMES = DATA_DIR / "real_skewer_outcomes.csv"
PAPER_FIGURES = DATA_DIR / "paper_figures.csv"
# per-food forces (N) of the robot's feeding config (ada_demos feeding/config),
# commented out there since 2018; read as what skewering each food takes on the
# robot (the insertion-force target of the calibration and the fidelity report)
ROBOT_FORCE = {
    "apple": 11.75,
    "banana": 6.13,
    "bell_pepper": 20.99,
    "broccoli": 21.63,
    "cauliflower": 21.63,
    "cantaloupe": 7.37,
    "carrot": 22.49,
    "celery": 17.48,
    "cherry_tomato": 11.36,
    "grape": 9.07,
    "strawberry": 6.63,
}
FORCE_BAND = 1.5  # a simulated force within this factor of ROBOT_FORCE agrees


def _version() -> str:
    try:
        return metadata.version("mjx_bite")
    except metadata.PackageNotFoundError:  # a source tree that was never installed
        return "0+unknown"


VERSION = _version()


@functools.cache
def paper_figures() -> dict[str, tuple[float, ...]]:
    """The robot experiment's success per pitch (VS, TV, TA) for each banana.

    Returns:
      food -> (VS, TV, TA) success rates, from data/paper_figures.csv.
    """
    rows: dict[str, dict[str, float]] = {}
    with open(PAPER_FIGURES, newline="") as f:
        for row in csv.DictReader(f):
            rows.setdefault(row["food"], {})[row["pitch"]] = float(row["success"])
    return {food: tuple(by[p] for p in PITCHES) for food, by in rows.items()}
