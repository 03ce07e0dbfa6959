"""Food library: physical parameters per food, stacked into arrays for sampling.

A food is physical parameters only (no success rates): shape class and size
distribution (axis 0 of half_size is the major axis), density, plate
friction, and the tine-food model's strengths (see ``tines``), each with a
per-instance spread. The values live in ``configs/foods.py``; this module
validates them and turns them into a ``FoodTable`` of [F]-leading arrays.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np

SHAPES = ("ellipsoid", "box", "capsule")  # index = shape class

# numeric fields of a food entry (besides shape) and their allowed ranges
_RANGES = {
    "density": (50.0, 3000.0),  # kg/m^3
    "friction": (0.01, 2.0),  # plate friction coefficient
    "pen_pressure": (1e3, 1e8),  # Pa
    "shaft_shear": (1.0, 1e6),  # Pa
    "bearing": (1e2, 1e8),  # Pa
    "support": (0.0, 10.0),  # [-]
    "damage_len": (1e-4, 1.0),  # m
    "size_spread": (0.0, 0.5),  # relative (uniform +-)
    "strength_spread": (0.0, 2.0),  # log-normal sigma of the strengths
}
STRENGTHS = ("pen_pressure", "shaft_shear", "bearing", "support", "damage_len")


class FoodSpec(NamedTuple):
    """Nominal physical parameters of one food."""

    shape: str  # one of SHAPES
    half_size: tuple[float, float, float]  # m, nominal, major axis first
    density: float  # kg/m^3
    friction: float  # item-plate friction coefficient
    pen_pressure: float  # Pa, tip cutting pressure
    shaft_shear: float  # Pa, shaft shear (holding) stress
    bearing: float  # Pa, lateral bearing pressure
    support: float  # axial holding per unit lateral load on the tines
    damage_len: float  # m, lateral slip through the flesh that destroys the grip
    size_spread: float = 0.15  # relative uniform spread of each half-size
    strength_spread: float = 0.4  # log-normal sigma of each strength


class FoodTable(NamedTuple):
    """All foods of a library as arrays ([F]-leading, numpy)."""

    names: tuple[str, ...]
    shape: np.ndarray  # [F] int32
    half_size: np.ndarray  # [F, 3] float32
    density: np.ndarray  # [F] float32
    friction: np.ndarray  # [F] float32
    strengths: np.ndarray  # [F, 5] float32, STRENGTHS order
    size_spread: np.ndarray  # [F] float32
    strength_spread: np.ndarray  # [F] float32


def validate(name: str, spec: FoodSpec) -> FoodSpec:
    """Returns spec if it is physically sensible, else raises ValueError."""
    if spec.shape not in SHAPES:
        raise ValueError(f"food {name!r}: shape {spec.shape!r} not in {SHAPES}")
    h = np.asarray(spec.half_size, np.float64)
    if h.shape != (3,) or np.any(h <= 0.0005) or np.any(h > 0.05):
        raise ValueError(
            f"food {name!r}: half_size {spec.half_size} outside (0.5, 50] mm"
        )
    if h[0] < h[1] or h[0] < h[2]:
        raise ValueError(f"food {name!r}: half_size[0] must be the major axis")
    if spec.shape == "capsule" and abs(h[1] - h[2]) > 1e-9:
        raise ValueError(f"food {name!r}: a capsule needs half_size[1] == half_size[2]")
    for field, (lo, hi) in _RANGES.items():
        v = getattr(spec, field)
        if not (lo <= v <= hi):
            raise ValueError(f"food {name!r}: {field}={v} outside [{lo}, {hi}]")
    return spec


def make_library(entries: Mapping[str, Mapping]) -> dict[str, FoodSpec]:
    """Builds validated FoodSpecs from plain dicts (e.g. configs/foods.py)."""
    if not entries:
        raise ValueError("empty food library")
    lib = {}
    for name, entry in entries.items():
        unknown = set(entry) - set(FoodSpec._fields)
        if unknown:
            raise ValueError(f"food {name!r}: unknown fields {sorted(unknown)}")
        values = dict(entry)
        values["half_size"] = tuple(float(x) for x in values["half_size"])
        lib[name] = validate(name, FoodSpec(**values))
    return lib


def food_table(library: Mapping[str, FoodSpec]) -> FoodTable:
    """Stacks a library into a FoodTable (insertion order = food index)."""
    specs = list(library.values())
    f32 = np.float32
    return FoodTable(
        names=tuple(library),
        shape=np.array([SHAPES.index(s.shape) for s in specs], np.int32),
        half_size=np.array([s.half_size for s in specs], f32),
        density=np.array([s.density for s in specs], f32),
        friction=np.array([s.friction for s in specs], f32),
        strengths=np.array([[getattr(s, k) for k in STRENGTHS] for s in specs], f32),
        size_spread=np.array([s.size_spread for s in specs], f32),
        strength_spread=np.array([s.strength_spread for s in specs], f32),
    )


def with_params(
    library: Mapping[str, FoodSpec], name: str, **changes: float
) -> dict[str, FoodSpec]:
    """Copy of library with some fields of one food replaced (validated)."""
    if name not in library:
        raise ValueError(f"unknown food {name!r}")
    lib = dict(library)
    lib[name] = validate(name, library[name]._replace(**changes))
    return lib
