"""The six skewering actions as fork trajectories relative to the item's pose.

Action index = 2 * pitch + roll: VS0, VS90, TV0, TV90, TA0, TA90.

* pitch VS: tines vertical, inserted straight down;
  TV: tines tilted by TILT from vertical, inserted straight down;
  TA: tines tilted by TILT, inserted along the tines.
* roll 0: the fork's tilt plane contains the item's major axis, so the row of
  tines lies across the item; roll 90: the row of tines lies along the major
  axis (all four tines in a long item).

A trajectory (all relative to the item's centre and yaw): start CLEARANCE
above the item's top along the approach direction, insert at INSERT_SPEED to
the target depth, pause, lift by LIFT with a smooth profile, hold. Execution
noise (position, angles, depth) is drawn from an explicit key.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from mjx_bite.constants import ACTION_NAMES, NUM_ACTIONS  # noqa: F401 (re-exported)
from mjx_bite.sim.rotations import rot_x, rot_z

TILT = 0.5  # rad (~29 deg) from vertical, as on the real robot
INSERT_SPEED = 0.08  # m/s along the path
CLEARANCE = 0.01  # m above the item's top at the start (vertical)
PAUSE = 0.1  # s
LIFT = 0.06  # m
LIFT_TIME = 0.35  # s
DEPTH_FRACTION = 0.75  # of the item's height
# The fork pushes at least this far below the item's top unless the support
# stops it first: a thin item on the hard plate is pinned against it, while on
# a leaf (background `give` > 0) the tines pass through the item into the leaf.
MIN_PUSH = 0.008  # m
MIN_FLOOR_GAP = 0.0015  # m, tips stop this far above the plate
MAX_TINE_DEPTH = 0.8  # of the tine length (the fork neck never enters)


class ExecNoise(NamedTuple):
    """Execution noise of one attempt ([] float32 unless noted)."""

    xy: jax.Array  # [2] m, target offset on the plate
    roll: jax.Array  # rad
    pitch: jax.Array  # rad
    depth: jax.Array  # m


class NoiseScale(NamedTuple):
    """Standard deviations of the execution noise."""

    xy: float = 0.002
    roll: float = 0.08
    pitch: float = 0.05
    depth: float = 0.0015


class Plan(NamedTuple):
    """A fork trajectory (world frame)."""

    rot: jax.Array  # [3, 3] fork rotation (+z along the tines)
    quat: jax.Array  # [4] the same rotation as a (w, x, y, z) quaternion
    start: jax.Array  # [3] tips' centre at t = 0
    end: jax.Array  # [3] tips' centre at the end of the insertion
    insert_time: jax.Array  # [] s


def sample_noise(key: jax.Array, scale: NoiseScale = NoiseScale()) -> ExecNoise:
    """Draws one attempt's execution noise."""
    key_xy, key_roll, key_pitch, key_depth = jax.random.split(key, 4)
    return ExecNoise(
        xy=scale.xy * jax.random.normal(key_xy, (2,)),
        roll=scale.roll * jax.random.normal(key_roll, ()),
        pitch=scale.pitch * jax.random.normal(key_pitch, ()),
        depth=scale.depth * jax.random.normal(key_depth, ()),
    )


def fork_rotation(heading: jax.Array, tilt: jax.Array) -> jax.Array:
    """Fork rotation: tines down, tilted by `tilt` towards the heading direction.

    The fork's +z (along the tines) is (sin(tilt) * h, -cos(tilt)) with h the
    horizontal unit vector at angle `heading`; the tine row (+x) is horizontal
    and perpendicular to h.
    """
    return rot_z(heading - jnp.pi / 2) @ rot_x(tilt + jnp.pi)


def fork_quat(heading: jax.Array, tilt: jax.Array) -> jax.Array:
    """Quaternion (w, x, y, z) of fork_rotation(heading, tilt)."""
    half_z, half_x = 0.5 * (heading - jnp.pi / 2), 0.5 * (tilt + jnp.pi)
    cz, sz, cx, sx = jnp.cos(half_z), jnp.sin(half_z), jnp.cos(half_x), jnp.sin(half_x)
    return jnp.stack([cz * cx, cz * sx, sz * sx, sz * cx])


def plan(
    action: jax.Array,
    xy: jax.Array,
    yaw: jax.Array,
    top: jax.Array,
    height: jax.Array,
    noise: ExecNoise,
    give: jax.Array | float = 0.0,
) -> Plan:
    """Fork trajectory of one action on one item.

    Args:
      action: [] int32 action index (2 * pitch + roll).
      xy: [2] item centre on the plate (m).
      yaw: [] major-axis direction (rad).
      top: [] height of the item's top above the plate (m).
      height: [] item height (m).
      noise: execution noise.
      give: [] m the support lets the tips pass below its surface (0 on the
        plate; see scene.Background).

    Returns:
      The Plan.
    """
    pitch, roll = action // 2, action % 2
    tilt = jnp.where(pitch == 0, 0.0, TILT) + noise.pitch
    along_tines = pitch != 1  # VS and TA move along the tines, TV straight down
    heading = yaw + jnp.where(roll == 1, jnp.pi / 2, 0.0) + noise.roll
    rot = fork_rotation(heading, tilt)
    axis = rot[:, 2]
    push = jnp.maximum(DEPTH_FRACTION * height, MIN_PUSH) + noise.depth
    depth = jnp.minimum(push, height - MIN_FLOOR_GAP + give)
    depth = jnp.clip(depth, 0.001, MAX_TINE_DEPTH * 0.025 * jnp.cos(tilt))
    end = jnp.concatenate([xy + noise.xy, (top - depth)[None]])
    direction = jnp.where(along_tines, axis, jnp.array([0.0, 0.0, -1.0]))
    dist = (depth + CLEARANCE) / jnp.maximum(-direction[2], 0.2)
    start = end - direction * dist
    return Plan(
        rot=rot,
        quat=fork_quat(heading, tilt),
        start=start,
        end=end,
        insert_time=dist / INSERT_SPEED,
    )


def path_shares(p: Plan) -> jax.Array:
    """Insertion path along and across the tines: [2] (cos phi, sin phi).

    phi is the angle between the path (start -> end) and the tines: 0 for VS
    and TA, which move along the tines; TILT (plus noise) for TV, which moves
    straight down with tilted tines.
    """
    move = p.rot.T @ (p.end - p.start)  # fork frame, +z along the tines
    move = move / jnp.linalg.norm(move)
    return jnp.stack([move[2], jnp.hypot(move[0], move[1])])


def target(p: Plan, t: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Fork tips' target position [3] and velocity [3] at time t (s)."""
    ins = jnp.clip(t / p.insert_time, 0.0, 1.0)
    vel_ins = jnp.where((t >= 0.0) & (t < p.insert_time), 1.0 / p.insert_time, 0.0)
    s = jnp.clip((t - p.insert_time - PAUSE) / LIFT_TIME, 0.0, 1.0)
    up = jnp.array([0.0, 0.0, LIFT])
    ds = jnp.where((s > 0.0) & (s < 1.0), 6.0 * s * (1.0 - s) / LIFT_TIME, 0.0)
    pos = p.start + ins * (p.end - p.start) + up * (s * s * (3.0 - 2.0 * s))
    vel = vel_ins * (p.end - p.start) + up * ds
    return pos, vel


def lift_end_time(p: Plan) -> jax.Array:
    """Time (s) at which the lift is complete."""
    return p.insert_time + PAUSE + LIFT_TIME
