"""Simulated wrist force/torque sensor: the wrench the fork's mount feels.

The reading is the sum of the forces on the fork below its mount, other than
gravity (tared, as on the robot): the tine-food coupling and the fork's
contacts. The coupling is the six spatial tendons of ``tines``: each straight
branch (food-side site A, fork-side site B) carries the tendon's constraint
force f (MuJoCo's generalized force along the tendon length, qfrc = J^T f), so
it pushes the fork's site with f (B - A) / |B - A|. The fork's geoms do not
collide (the tines pierce food through the tendons instead), so its contacts
are analytic: each tine tip below the support's hard surface (the plate, or
`give` below a leaf's surface) is pushed up with PLATE_STIFFNESS per metre,
and tines embedded past MAX_TINE_DEPTH of their length (the neck meeting the
item) are pushed back along the tines alike. These contacts only enter the
reading: they stop the fork through the until-touch controller's trip.

The torque is taken about the sensor's point, SENSOR_OFFSET above the tips'
centre along the fork axis; both are reported in the fork frame (the sensor's
axes are the fork's).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_bite.sim import tines

SENSOR_OFFSET = 0.1  # m from the tips' centre to the sensor, up the fork axis
# N/m, the plate (or the neck) in series with the fork and the arm's own give:
# 25 N (the 2019 threshold) at 2.5 mm, and 1 N per 2 ms step at 0.05 m/s, so
# a trip's reading is within about 1 N of its threshold; the fork's mount then
# stops within about 0.5 mm (the weld's time constant), a few N more
PLATE_STIFFNESS = 1e4
MAX_TINE_DEPTH = 0.8  # of the tine length: past it the neck meets the item


def wrench(
    site_xpos: jax.Array,
    branches: tuple[tuple[int, int, int], ...],
    tendon_force: jax.Array,
    fork_pos: jax.Array,
    fork_rot: jax.Array,
    lengths: jax.Array,
    give: jax.Array,
) -> tuple[jax.Array, jax.Array]:
    """Force and torque on the fork, world frame, torque about the sensor point.

    Args:
      site_xpos: [nsite, 3] site positions of the current data.
      branches: scene.Scene.tendon_branches, (tendon slot, food site, fork site).
      tendon_force: [6] constraint force of each coupling tendon (N).
      fork_pos, fork_rot: [3], [3, 3] fork frame (tips' centre, +z along the
        tines towards the tips).
      lengths: [NUM_TINES] embedded tine lengths (m).
      give: [] m the support lets the tips pass below its surface.

    Returns:
      (force [3] N, torque [3] Nm), world frame.
    """
    slot = jnp.array([b[0] for b in branches])
    a = site_xpos[jnp.array([b[1] for b in branches])]  # [B, 3] food side
    b = site_xpos[jnp.array([b[2] for b in branches])]  # [B, 3] fork side
    u = (b - a) / jnp.linalg.norm(b - a, axis=-1, keepdims=True)
    forces = tendon_force[slot][:, None] * u  # [B, 3] on the fork's sites
    axis = fork_rot[:, 2]
    point = fork_pos - SENSOR_OFFSET * axis
    # the force acts along the branch's line, so about the sensor point its
    # moment is that of the food-side site (the fork's sites sit 1 m away)
    torque = jnp.sum(jnp.cross(a - point[None, :], forces), axis=0)
    force = jnp.sum(forces, axis=0)
    # analytic contacts: tips against the support, the neck against the item
    x = jnp.asarray(tines.TINE_X, jnp.float32)[:, None]
    tips = fork_pos[None, :] + x * fork_rot[None, :, 0]  # [T, 3]
    press = PLATE_STIFFNESS * jnp.maximum(-(tips[:, 2] + give), 0.0)  # [T]
    plate = jnp.stack([jnp.zeros_like(press), jnp.zeros_like(press), press], -1)
    excess = jnp.maximum(jnp.max(lengths) - MAX_TINE_DEPTH * tines.TINE_LENGTH, 0.0)
    neck = -PLATE_STIFFNESS * excess * axis  # along the axis: no moment about it
    force = force + jnp.sum(plate, axis=0) + neck
    torque = torque + jnp.sum(jnp.cross(tips - point[None, :], plate), axis=0)
    return force, torque


def fork_frame(fork_rot: jax.Array, force: jax.Array, torque: jax.Array) -> jax.Array:
    """[6] (force, torque) in the fork's (the sensor's) frame."""
    return jnp.concatenate([fork_rot.T @ force, fork_rot.T @ torque])
