"""The learner axis of a sweep: a grid of hyperparameters x seeds, and its keys.

Grid points x seeds are flattened into one axis of L learners (seed-major within
a point); seed s gets the same key at every point (common random numbers).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite import bandits
from mjx_bite.bandits.base import Hyper

HYPER_FIELDS = Hyper._fields  # ("alpha", "reg", "epsilon", "gamma", "strength")


class Grid(NamedTuple):
    """A Cartesian grid of hyperparameters x seeds, flattened to L learners."""

    hyper: Hyper  # each leaf [L] float32
    seed: np.ndarray  # [L] uint32; seed s gets the same key at every grid point
    point: np.ndarray  # [L] int32 grid-point index of each learner
    points: tuple[dict[str, float | None], ...]  # per point: used values, None unused


def build_grid(
    algorithm: str,
    axes: Mapping[str, Sequence[float]],
    num_seeds: int,
    defaults: Hyper = Hyper(),
) -> Grid:
    """Cartesian product of the axes the algorithm uses, times seeds.

    Axes an algorithm ignores (alpha for egreedy, epsilon for linucb, gamma for
    the undiscounted learners) are dropped for it rather than replicated, and
    reported as None.

    Args:
      algorithm: a name in bandits.ALGORITHMS.
      axes: hyperparameter name -> values; names outside Hyper's fields are errors.
      num_seeds: S >= 1.
      defaults: values of used fields that have no axis.

    Returns:
      Grid with L = (number of points) * S learners, seed-major within a point.
    """
    unknown = sorted(set(axes) - set(HYPER_FIELDS))
    if unknown:
        raise ValueError(
            f"unknown hyperparameter axes {unknown}; known: {HYPER_FIELDS}"
        )
    if not (isinstance(num_seeds, int | np.integer) and num_seeds >= 1):
        raise ValueError(f"num_seeds must be a positive integer, got {num_seeds!r}")
    used = bandits.uses(algorithm)
    values = {}
    for name in HYPER_FIELDS:
        if name not in used:
            values[name] = (None,)
            continue
        vals = tuple(axes.get(name, (getattr(defaults, name),)))
        if not vals:
            raise ValueError(f"axis {name!r} is empty")
        values[name] = vals
    for name in used:
        bandits.validate_hyper(**{name: np.asarray(values[name], np.float64)})
    points = tuple(
        dict(zip(HYPER_FIELDS, combo, strict=True))
        for combo in itertools.product(*(values[n] for n in HYPER_FIELDS))
    )
    num_points = len(points)
    leaves = []
    for name in HYPER_FIELDS:
        col = [
            p[name] if p[name] is not None else getattr(defaults, name) for p in points
        ]
        leaves.append(jnp.asarray(np.repeat(np.asarray(col, np.float32), num_seeds)))
    return Grid(
        hyper=Hyper(*leaves),
        seed=np.tile(np.arange(num_seeds, dtype=np.uint32), num_points),
        point=np.repeat(np.arange(num_points, dtype=np.int32), num_seeds),
        points=points,
    )


def learner_keys(seed: jax.Array, base_seed: int) -> jax.Array:
    """[L] typed keys: key(base_seed) folded with each learner's seed index."""
    base = jax.random.key(base_seed)
    return jax.vmap(lambda s: jax.random.fold_in(base, s))(seed)
