"""Per-instance sampling: one sampled variant of a food on a background."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.sim import foods as foods_lib
from mjx_bite.sim.tines import TineParams

PLATE_RADIUS_XY = 0.02  # m, item centres are spread over this disc
WALL_GAP = (0.0005, 0.004)  # m, uniform gap between the item and the rim
FRICTION_SPREAD = 0.2  # log-normal sigma of the plate friction per instance
# The support coefficient is a property of how flesh wraps a shaft, far less
# variable than the strengths: its log-normal sigma is fixed.
SUPPORT_SPREAD = 0.25
_SUPPORT = foods_lib.STRENGTHS.index("support")


class Instances(NamedTuple):
    """Sampled items ([N]-leading jax arrays; index i is one instance)."""

    food: jax.Array  # [N] int32 index into the FoodTable
    background: jax.Array  # [N] int32 index into scene.BACKGROUNDS
    shape: jax.Array  # [N] int32 shape class (0 ellipsoid, 1 box, 2 capsule)
    half_size: jax.Array  # [N, 3] float32 m, axis 0 = major axis
    yaw: jax.Array  # [N] float32 rad, major-axis direction on the plate
    xy: jax.Array  # [N, 2] float32 m, item centre
    density: jax.Array  # [N] float32 kg/m^3
    friction: jax.Array  # [N] float32 item-plate friction (before background)
    tine: TineParams  # fields [N] float32
    wall_gap: jax.Array  # [N] float32 m (used on the wall background)


def _sample_one(key, food, background, table):
    key_size, key_strength, key_yaw, key_xy, key_gap, key_rho, key_mu = (
        jax.random.split(key, 7)
    )
    spread = table.size_spread[food]
    scale = 1.0 + spread * jax.random.uniform(key_size, (3,), minval=-1.0, maxval=1.0)
    half = table.half_size[food] * scale
    shape = table.shape[food]
    # a capsule is round in cross-section; keep the major axis the longest
    half = jnp.where(
        shape == foods_lib.SHAPES.index("capsule"), half.at[2].set(half[1]), half
    )
    half = half.at[0].set(jnp.maximum(half[0], jnp.max(half[1:])))
    z = jax.random.normal(key_strength, (len(foods_lib.STRENGTHS),))
    strengths = table.strengths[food] * jnp.exp(table.strength_spread[food] * z)
    strengths = strengths.at[_SUPPORT].set(
        table.strengths[food, _SUPPORT] * jnp.exp(SUPPORT_SPREAD * z[_SUPPORT])
    )
    return Instances(
        food=food,
        background=background,
        shape=shape,
        half_size=half,
        yaw=jax.random.uniform(key_yaw, (), minval=-jnp.pi, maxval=jnp.pi),
        xy=PLATE_RADIUS_XY * jax.random.uniform(key_xy, (2,), minval=-1.0, maxval=1.0),
        density=table.density[food] * (1.0 + 0.05 * jax.random.normal(key_rho, ())),
        friction=table.friction[food]
        * jnp.exp(FRICTION_SPREAD * jax.random.normal(key_mu, ())),
        tine=TineParams(*[strengths[i] for i in range(len(foods_lib.STRENGTHS))]),
        wall_gap=jax.random.uniform(
            key_gap, (), minval=WALL_GAP[0], maxval=WALL_GAP[1]
        ),
    )


def respread(
    tine: TineParams,
    nominal: np.ndarray,
    old_spread: np.ndarray,
    new_spread: np.ndarray,
) -> TineParams:
    """The same instances' strengths as if sampled with another spread.

    _sample_one draws strength = nominal * exp(spread * z) (the support with
    sigma SUPPORT_SPREAD), so an instance keeps its z and only its distance from
    the nominal value scales: nominal * (strength / nominal) ** (new / old).
    Lets a calibration rank spreads on common random numbers.

    Args:
      tine: TineParams of N instances ([N] arrays).
      nominal: [N, len(STRENGTHS)] nominal strengths of each instance's food.
      old_spread, new_spread: [N] strength_spread sampled with / wanted.

    Returns:
      TineParams with the support unchanged and the other strengths respread.
    """
    old = np.asarray(old_spread, np.float64)
    # an instance drawn with spread 0 sits at the nominal value: nothing to scale
    power = np.where(old > 0.0, np.asarray(new_spread) / np.maximum(old, 1e-12), 1.0)
    values = []
    for j, name in enumerate(foods_lib.STRENGTHS):
        x = np.asarray(getattr(tine, name), np.float64)
        if j != _SUPPORT:
            x = nominal[:, j] * (x / nominal[:, j]) ** power
        values.append(x.astype(np.float32))
    return TineParams(*values)


def rim_direction(xy: jax.Array) -> jax.Array:
    """Horizontal unit vector [2] from the plate's centre through the item at xy [2].

    An item within 1 mm of the centre has the rim on its +x side.
    """
    norm = jnp.linalg.norm(xy)
    return jnp.where(
        norm > 1e-3, xy / jnp.maximum(norm, 1e-3), jnp.array([1.0, 0.0], xy.dtype)
    )


def sample_instances(
    key: jax.Array,
    table: foods_lib.FoodTable,
    food: np.ndarray,
    background: np.ndarray,
) -> Instances:
    """Samples one instance per (food, background) entry.

    Args:
      key: PRNG key; instance i uses fold_in(key, i), so a prefix of a longer
        request gives the same instances.
      table: the FoodTable.
      food: [N] int food index per instance.
      background: [N] int background index per instance.

    Returns:
      Instances with leading axis N.
    """
    food = np.asarray(food, np.int32)
    background = np.asarray(background, np.int32)
    if food.shape != background.shape or food.ndim != 1:
        raise ValueError("food and background must be equal-length 1-D arrays")
    if food.size and (food.min() < 0 or food.max() >= len(table.names)):
        raise ValueError(f"food index outside [0, {len(table.names)})")
    if background.size and (background.min() < 0 or background.max() > 2):
        raise ValueError("background index outside [0, 3)")
    jtable = jax.tree.map(jnp.asarray, table._replace(names=()))
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(food.size))
    return jax.vmap(_sample_one, in_axes=(0, 0, 0, None))(
        keys, jnp.asarray(food), jnp.asarray(background), jtable
    )


def grid_indices(
    num_foods: int, num_backgrounds: int, num_instances: int
) -> tuple[np.ndarray, np.ndarray]:
    """Food and background index of every instance of a full grid.

    Instance order is food-major, then background, then instance number.

    Returns:
      food [F*B*n] int32 and background [F*B*n] int32.
    """
    f, b, _ = np.meshgrid(
        np.arange(num_foods),
        np.arange(num_backgrounds),
        np.arange(num_instances),
        indexing="ij",
    )
    return f.ravel().astype(np.int32), b.ravel().astype(np.int32)


def take(instances: Instances, index) -> Instances:
    """Instances at index (an int gives one unbatched instance)."""
    return jax.tree.map(lambda x: x[index], instances)
