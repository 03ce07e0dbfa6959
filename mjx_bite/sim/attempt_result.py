"""What one skewering attempt returns (skewer.make_attempt's results)."""

from __future__ import annotations

from typing import NamedTuple

import jax


class Outcome(NamedTuple):
    """Result of one attempt."""

    success: jax.Array  # [] bool
    valid: jax.Array  # [] bool, False when the physics produced NaN
    peak_axial_force: jax.Array  # [] float32 N
    embedded_depth: jax.Array  # [] float32 m, max embedded tine length
    insertion_slip: jax.Array  # [] float32 m, item travel on the plate while inserting
    # [NUM_HAPTIC = 64, 6] float32 wrist sensor (force N, torque Nm about the sensor
    # point; fork frame), mean over each sample's steps
    haptic: jax.Array
    final_height: jax.Array  # [] float32 m, rise of the item's centre at the end
    lateral_slip: jax.Array  # [] float32 m, lateral tine travel through the flesh
    # None only from stand-ins for the physics (tests of the batching code)
    peak_force: jax.Array | None = None  # [] float32 N, peak sensor force norm
    peak_torque: jax.Array | None = None  # [] float32 Nm, peak sensor torque norm
    tripped: jax.Array | None = None  # [] bool, the until-touch controller tripped


class Trace(NamedTuple):
    """Poses of one attempt at the NUM_HAPTIC sample times (for tests and pictures)."""

    qpos: jax.Array  # [NUM_HAPTIC, nq] float32 joint positions at each sample's end
    target: jax.Array  # [NUM_HAPTIC, 3] fork target at the same times
    geom_size: jax.Array  # [ngeom, 3] instance geom sizes
    geom_pos: jax.Array  # [ngeom, 3]
    geom_quat: jax.Array  # [ngeom, 4]
    held: jax.Array  # [NUM_HAPTIC] bool, success if judged at each sample's end
