"""The mjx.Model of one attempt: the item's size, mass, friction, background.

Everything that differs between attempts is a Model field set here, so items
of every shape class and background share one compiled rollout program
(skewer.make_attempt).
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from mjx_bite.sim import actions, backend, randomize, tines
from mjx_bite.sim import scene as scene_lib
from mjx_bite.sim.randomize import Instances

INACTIVE_SIZE = 1e-4  # m, size of the food geoms of the other shape classes


def mass_inertia(shape, half, density):
    """Mass [] and principal inertia [3] of an item of shape class `shape`."""
    a, b, c = half[0], half[1], half[2]
    radius, hl = b, jnp.maximum(a - b, 0.0)
    vol = jnp.stack(
        [
            4.0 / 3.0 * math.pi * a * b * c,
            8.0 * a * b * c,
            math.pi * radius**2 * 2.0 * hl + 4.0 / 3.0 * math.pi * radius**3,
        ]
    )[shape]
    mass = density * vol
    ell = mass / 5.0 * jnp.stack([b * b + c * c, a * a + c * c, a * a + b * b])
    box = mass / 3.0 * jnp.stack([b * b + c * c, a * a + c * c, a * a + b * b])
    cyl_t = mass * (3.0 * radius**2 + 4.0 * a * a) / 12.0
    cyl = jnp.stack([mass * radius**2 / 2.0, cyl_t, cyl_t])
    return mass, jnp.stack([ell, box, cyl])[shape]


def _extent(shape, half, u_local):
    """Support distance of the item's footprint along the horizontal unit u."""
    ell = jnp.sqrt((half[0] * u_local[0]) ** 2 + (half[1] * u_local[1]) ** 2)
    flat = half[0] * jnp.abs(u_local[0]) + half[1] * jnp.abs(u_local[1])
    return jnp.where(shape == 0, ell, flat)


def instance_model(scn: scene_lib.Scene, bgs: dict, inst: Instances, p: actions.Plan):
    """Model with the item, background and rotation sites of one attempt.

    Args:
      scn: the compiled scene.
      bgs: scene.background_arrays(...) (numpy [3, ...] per field).
      inst: one instance (no batch axis).
      p: the attempt's actions.Plan (its rotation places the rotation sites).
    """
    m = scn.model
    shape, half = inst.shape, inst.half_size
    tiny = jnp.full((3,), INACTIVE_SIZE)
    capsule = jnp.stack([half[1], jnp.maximum(half[0] - half[1], INACTIVE_SIZE), 0.0])
    sizes = [half, half, capsule]
    geom_size = m.geom_size
    fric = inst.friction * jnp.asarray(bgs["friction_scale"])[inst.background]
    geom_friction = m.geom_friction
    solref = jnp.asarray(bgs["solref"])[inst.background]
    solimp = jnp.asarray(bgs["solimp"])[inst.background]
    geom_solref, geom_solimp = m.geom_solref, m.geom_solimp
    on_warp = scn.spec.backend == "warp"
    rbound, aabb = m.geom_rbound, m.geom_aabb
    for k, g in enumerate(scn.food_geoms):
        if g < 0:  # a single-class scene: instances of other classes are invalid
            continue
        size = jnp.where(shape == k, sizes[k], tiny)
        geom_size = geom_size.at[g].set(size)
        if on_warp:  # its broadphase culls by these bounds
            radius, half_extent = backend.bounds(k, size)
            rbound = rbound.at[g].set(radius)
            aabb = aabb.at[g, 1].set(half_extent)
    # the plate has contact priority: its friction and softness are the pair's
    f = scn.floor_geom
    geom_friction = geom_friction.at[f, 0].set(fric)
    geom_solref = geom_solref.at[f].set(solref)
    geom_solimp = geom_solimp.at[f, :3].set(solimp)
    # the rim: a vertical plane on the side of the item away from the plate's
    # centre, where a real plate's rim is (and where the camera image shows it).
    # It belongs to the instance, not to the action: whether a tilted fork
    # pushes the item towards the rim, along it or away from it depends on the
    # heading the action takes relative to the item.
    out = randomize.rim_direction(inst.xy)
    cy, sy = jnp.cos(inst.yaw), jnp.sin(inst.yaw)
    out_local = jnp.stack([cy * out[0] + sy * out[1], -sy * out[0] + cy * out[1]])
    reach = _extent(shape, half, out_local) + inst.wall_gap
    has_wall = jnp.asarray(bgs["wall"])[inst.background]
    wall_pos = jnp.concatenate([inst.xy + reach * out, jnp.array([0.03])])
    # without a rim the (infinite) plane waits far behind, still facing the item
    far = jnp.concatenate([inst.xy + scene_lib.PARK * out, jnp.array([0.03])])
    wall_pos = jnp.where(has_wall, wall_pos, far)
    h = math.sqrt(0.5)  # quaternion turning the plane's normal (+z) to -out
    wall_quat = jnp.stack([jnp.asarray(h), h * out[1], -h * out[0], jnp.asarray(0.0)])
    mass, inertia = mass_inertia(shape, half, inst.density)
    b = scn.food_body
    invw = m.body_invweight0.at[b].set(
        m.body_invweight0[b]
        * jnp.stack([m.body_mass[b] / mass, 3e-6 / jnp.mean(inertia)])
    )
    # rotation-tendon sites along the fork's x and y axes, in the food frame
    food_rot = jnp.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ex, ey = food_rot.T @ p.rot[:, 0], food_rot.T @ p.rot[:, 1]
    site_pos = m.site_pos
    for sid, v in zip(scn.food_sites, (ex, -ex, ey, -ey)):
        site_pos = site_pos.at[sid].set(tines.ROT_LEVER * v)
    bounds = {"geom_rbound": rbound, "geom_aabb": aabb} if on_warp else {}
    return m.tree_replace(
        {
            **bounds,
            "geom_size": geom_size,
            "geom_friction": geom_friction,
            "geom_solref": geom_solref,
            "geom_solimp": geom_solimp,
            "geom_pos": m.geom_pos.at[scn.wall_geom].set(wall_pos),
            "geom_quat": m.geom_quat.at[scn.wall_geom].set(wall_quat),
            "body_mass": m.body_mass.at[b].set(mass),
            "body_inertia": m.body_inertia.at[b].set(inertia),
            "body_invweight0": invw,
            "site_pos": site_pos,
        }
    )
