"""Batched RGB-D crops of food instances, ray-cast with ``mjx.ray``.

MJX-JAX has no rasterizer, so a crop is one ``mjx.ray`` per pixel from a
pinhole camera straight above the item (vmapped over pixels, then over
instances). The camera scene is our own small MJCF: an infinite plate plane, a
plate-rim capsule (shown for the ``wall`` background), a flat lettuce leaf
(``lettuce``) and one food geom per shape class (ellipsoid, box, capsule).
Per instance the sizes, poses and visibility (``geom_rgba`` alpha, which
``mjx.ray`` honours) are set through model/data fields, so every shape class
shares one compiled program. Colour comes from the per-food appearance table
(``appearance.py``), textured in the item's own frame, shaded with normals taken
from the depth map, and perturbed per instance (colour, lighting, pixel and
depth noise).

Image convention: ``rgbd[i, j]`` is the ray through plate point
``centre + crop_half_width * (u_j, u_i)`` with ``u`` the pixel centres in
[-1, 1] (row index follows +y, column index +x); channels are RGB in [0, 1] and
the camera depth in metres along the optical axis.

Default resolution is 32 x 32 (``RenderParams.resolution``): on the 2-core CPU
the featurizer's training cost grows with pixel count and 32 x 32 keeps seven
trained widths inside the CPU budget; 64 x 64 works unchanged where time allows.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_bite.perception.appearance import Appearance
from mjx_bite.sim.randomize import rim_direction
from mjx_bite.sim.rotations import rot_z

_SCENE_XML = """
<mujoco model="bite_camera">
  <asset><material name="plate" rgba="1 1 1 1"/></asset>
  <worldbody>
    <geom name="plate" type="plane" size="5 5 1" material="plate"/>
    <geom name="rim" type="capsule" size="0.008 0.15"/>
    <geom name="leaf" type="ellipsoid" size="0.065 0.04 0.0025"/>
    <geom name="food_ellipsoid" type="ellipsoid" size="0.01 0.01 0.01"/>
    <geom name="food_box" type="box" size="0.01 0.01 0.01"/>
    <geom name="food_capsule" type="capsule" size="0.01 0.01"/>
  </worldbody>
</mujoco>
"""
PLATE, RIM, LEAF, FOOD0 = 0, 1, 2, 3  # geom ids; food geom of shape s is FOOD0 + s
# Bump whenever a change to this module changes the crops it renders: it is
# part of the render cache key.
RENDER_REVISION = 2
NUM_GEOMS = 6
WALL, LETTUCE = 1, 2  # BACKGROUNDS indices
RIM_RADIUS = 0.008
LEAF_SIZE = (0.065, 0.04, 0.0025)

_PLATE_RGB = (0.93, 0.93, 0.90)
_RIM_RGB = (0.80, 0.82, 0.86)
_LEAF_RGB = (0.42, 0.70, 0.28)


class RenderParams(NamedTuple):
    """Static camera and noise settings (hashable: part of the program)."""

    resolution: int = 32  # pixels per side
    crop_half_width: float = 0.045  # m covered either side of the centre at z = 0
    camera_height: float = 0.30  # m above the plate
    centre_jitter: float = 0.004  # m sd of the crop centre (detection offset)
    light_jitter: float = 0.35  # sd of the light direction's horizontal part
    brightness_sd: float = 0.08  # log-normal exposure spread per instance
    pixel_noise: float = 0.02  # sd of additive RGB noise
    depth_noise: float = 0.001  # m sd of additive depth noise


class Instances(NamedTuple):
    """What the renderer needs of N instances (rows of an OutcomeTable)."""

    food: jax.Array  # [N] int32 index into the appearance rows
    background: jax.Array  # [N] int32 index into BACKGROUNDS
    shape: jax.Array  # [N] int32: 0 ellipsoid, 1 box, 2 capsule
    half_size: jax.Array  # [N, 3] float32 m
    yaw: jax.Array  # [N] float32 rad
    xy: jax.Array  # [N, 2] float32 m


class Crop(NamedTuple):
    """Rendered crop(s); leading [N] axis when batched."""

    rgbd: jax.Array  # [H, W, 4] float32: RGB in [0, 1], depth in m
    centre: jax.Array  # [2] float32 plate point under the camera axis


@functools.cache
def _mj_model() -> mujoco.MjModel:
    # the compiled C model is a constant; JAX arrays are made per trace below
    return mujoco.MjModel.from_xml_string(_SCENE_XML)


def make_scene() -> tuple[mjx.Model, mjx.Data]:
    """The camera scene as an MJX model and data (no caching of JAX values)."""
    model = mjx.put_model(_mj_model())
    return model, mjx.make_data(model)


def _frame_z_along(axis: jax.Array) -> jax.Array:
    """Rotation whose local z is the horizontal unit vector ``axis`` [3]."""
    up = jnp.array([0.0, 0.0, 1.0], jnp.float32)
    side = jnp.cross(axis, up)
    return jnp.stack([up, side, axis], axis=1)  # columns: x = up, y, z = axis


def _geom_layout(key: jax.Array, inst: Instances) -> tuple:
    """Sizes [6, 3], positions [6, 3], rotations [6, 3, 3], alpha [6] per geom."""
    k_gap, k_leaf, k_leaf_yaw = jax.random.split(key, 3)
    hs = inst.half_size
    on_leaf = inst.background == LETTUCE
    lift = jnp.where(on_leaf, 2.0 * LEAF_SIZE[2], 0.0)
    major = jnp.stack([jnp.cos(inst.yaw), jnp.sin(inst.yaw), jnp.zeros_like(inst.yaw)])
    rot_food = rot_z(inst.yaw)

    # Food: ellipsoid and box take the half sizes directly; the capsule's axis
    # (local z) lies along the major axis with the vertical half size as radius.
    radius = hs[2]
    half_len = jnp.maximum(hs[0] - radius, 1e-4)
    centre = jnp.concatenate([inst.xy, jnp.zeros(1, jnp.float32)])
    food_pos = centre + jnp.stack([0.0, 0.0, hs[2] + lift])

    # Rim: a straight capsule beside the item, on the side away from the plate
    # centre (the side the physics puts it on), just clear of its extent.
    out_dir = rim_direction(inst.xy)
    cos_t = jnp.abs(out_dir @ major[:2])
    sin_t = jnp.sqrt(jnp.maximum(1.0 - cos_t * cos_t, 0.0))
    extent = hs[0] * cos_t + hs[1] * sin_t
    gap = jax.random.uniform(k_gap, (), jnp.float32, 0.003, 0.012)
    out3 = jnp.concatenate([out_dir, jnp.zeros(1, jnp.float32)])
    rim_pos = centre + out3 * (extent + gap + RIM_RADIUS)
    rim_pos = rim_pos + jnp.stack([0.0, 0.0, RIM_RADIUS + 0.004])
    rim_axis = jnp.stack([-out_dir[1], out_dir[0], 0.0])

    leaf_off = jax.random.uniform(k_leaf, (2,), jnp.float32, -0.012, 0.012)
    leaf_yaw = jax.random.uniform(k_leaf_yaw, (), jnp.float32, 0.0, jnp.pi)
    leaf_pos = centre + jnp.concatenate([leaf_off, jnp.full(1, LEAF_SIZE[2])])

    sizes = jnp.stack(
        [
            jnp.array([5.0, 5.0, 1.0], jnp.float32),  # finite: avoids constant folding
            jnp.array([RIM_RADIUS, 0.15, 0.0], jnp.float32),
            jnp.array(LEAF_SIZE, jnp.float32),
            hs,
            hs,
            jnp.stack([radius, half_len, 0.0]),
        ]
    )
    pos = jnp.stack(
        [jnp.zeros(3, jnp.float32), rim_pos, leaf_pos, food_pos, food_pos, food_pos]
    )
    rots = jnp.stack(
        [
            jnp.eye(3, dtype=jnp.float32),
            _frame_z_along(rim_axis),
            rot_z(leaf_yaw),
            rot_food,
            rot_food,
            _frame_z_along(major),
        ]
    )
    shown = jnp.stack(
        [
            jnp.bool_(True),
            inst.background == WALL,
            on_leaf,
            inst.shape == 0,
            inst.shape == 1,
            inst.shape == 2,
        ]
    )
    return sizes, pos, rots, shown.astype(jnp.float32), leaf_yaw


def _food_colour(key, local, look: Appearance, num_pixels: int) -> jax.Array:
    """Textured food colour [P, 3] at food-frame coordinates ``local`` [P, 3]."""
    k_col, k_spot, k_on, k_phase, k_speck = jax.random.split(key, 5)
    base = look.base_rgb * (1.0 + look.rgb_sd * jax.random.normal(k_col, (3,)))
    num_spots = 8
    spots = jax.random.uniform(k_spot, (num_spots, 2), jnp.float32, -1.0, 1.0)
    active = jax.random.uniform(k_on, (num_spots,)) < look.spot_density
    dist2 = jnp.sum(jnp.square(local[:, None, :2] - spots[None]), axis=-1)
    weight = jnp.exp(-dist2 / jnp.square(look.spot_radius))
    weight = jnp.max(jnp.where(active[None], weight, 0.0), axis=1)
    colour = base[None] + weight[:, None] * (look.spot_rgb - base)[None]
    coord = jnp.where(look.stripe_across > 0.5, local[:, 0], local[:, 1])
    phase = jax.random.uniform(k_phase, (), jnp.float32, 0.0, 2.0 * jnp.pi)
    stripes = 1.0 + look.stripe_amp * jnp.sin(jnp.pi * look.stripe_freq * coord + phase)
    speck = 1.0 + look.speckle * jax.random.normal(k_speck, (num_pixels,))
    return colour * (stripes * speck)[:, None]


def _shade(height: jax.Array, light: jax.Array, pixel: float) -> jax.Array:
    """Lambertian shading [H, W] from normals of the height map [H, W]."""
    padded = jnp.pad(height, 1, mode="edge")
    gx = (padded[1:-1, 2:] - padded[1:-1, :-2]) / (2.0 * pixel)
    gy = (padded[2:, 1:-1] - padded[:-2, 1:-1]) / (2.0 * pixel)
    normal = jnp.stack([-gx, -gy, jnp.ones_like(gx)], axis=-1)
    normal = normal / jnp.linalg.norm(normal, axis=-1, keepdims=True)
    return 0.35 + 0.65 * jnp.maximum(normal @ light, 0.0)


def render_one(
    key: jax.Array, inst: Instances, look: Appearance, params: RenderParams
) -> Crop:
    """Renders one instance (no batch axis) as an RGB-D crop.

    Args:
      key: typed PRNG key of this instance (appearance and noise).
      inst: one instance (scalar / [3] / [2] fields).
      look: this instance's food's appearance row (scalar / [3] fields).
      params: static camera and noise settings.

    Returns:
      Crop with rgbd [R, R, 4] float32 and centre [2] float32.
    """
    k_layout, k_cam, k_light, k_food, k_plate, k_noise, k_depth = jax.random.split(
        key, 7
    )
    model, data = make_scene()
    sizes, pos, rots, shown, leaf_yaw = _geom_layout(k_layout, inst)
    rgba = jnp.concatenate([jnp.ones((NUM_GEOMS, 3), jnp.float32), shown[:, None]], 1)
    model = model.replace(geom_size=sizes, geom_rgba=rgba)
    data = data.replace(geom_xpos=pos, geom_xmat=rots)

    res, half_w, cam_h = params.resolution, params.crop_half_width, params.camera_height
    centre = inst.xy + params.centre_jitter * jax.random.normal(k_cam, (2,))
    cam = jnp.concatenate([centre, jnp.full(1, cam_h, jnp.float32)])
    u = (jnp.arange(res, dtype=jnp.float32) + 0.5) / res * 2.0 - 1.0
    uu, vv = jnp.meshgrid(u, u)  # uu varies along columns (x), vv along rows (y)
    dirs = jnp.stack(
        [uu * half_w / cam_h, vv * half_w / cam_h, -jnp.ones_like(uu)], axis=-1
    ).reshape(-1, 3)
    dirs = dirs / jnp.linalg.norm(dirs, axis=-1, keepdims=True)
    with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
        dist, gid = jax.vmap(lambda v: mjx.ray(model, data, cam, v))(dirs)
    dist = jnp.where(dist < 0.0, cam_h / -dirs[:, 2], dist)  # safety: plate at z=0
    hit = cam[None] + dist[:, None] * dirs
    depth = dist * -dirs[:, 2]  # along the optical axis

    food_pos = pos[FOOD0]
    local = (hit - food_pos[None]) @ rot_z(inst.yaw) / inst.half_size[None]
    food_rgb = _food_colour(k_food, local, look, res * res)
    leaf_local = (hit - pos[LEAF][None]) @ rot_z(leaf_yaw)
    veins = 1.0 + 0.08 * jnp.sin(
        60.0 * leaf_local[:, 1] + 20.0 * jnp.abs(leaf_local[:, 0])
    )
    tint = 1.0 + 0.02 * jax.random.normal(k_plate, (3,))
    table = jnp.stack(
        [
            jnp.array(_PLATE_RGB, jnp.float32) * tint,
            jnp.array(_RIM_RGB, jnp.float32) * tint,
            jnp.array(_LEAF_RGB, jnp.float32),
        ]
    )
    bg_rgb = table[jnp.clip(gid, 0, LEAF)]
    bg_rgb = jnp.where((gid == LEAF)[:, None], bg_rgb * veins[:, None], bg_rgb)
    rgb = jnp.where((gid >= FOOD0)[:, None], food_rgb, bg_rgb).reshape(res, res, 3)

    light_xy = params.light_jitter * jax.random.normal(k_light, (3,))
    light = jnp.stack([light_xy[0], light_xy[1], 1.0])
    light = light / jnp.linalg.norm(light)
    exposure = jnp.exp(params.brightness_sd * light_xy[2])
    pixel = 2.0 * half_w / res
    shade = _shade(cam_h - depth.reshape(res, res), light, pixel) * exposure
    rgb = rgb * shade[..., None]
    rgb = rgb + params.pixel_noise * jax.random.normal(k_noise, rgb.shape)
    rgb = jnp.clip(rgb, 0.0, 1.0)
    depth = depth.reshape(res, res) + params.depth_noise * jax.random.normal(
        k_depth, (res, res)
    )
    rgbd = jnp.concatenate([rgb, depth[..., None]], axis=-1)
    return Crop(rgbd=rgbd.astype(jnp.float32), centre=centre.astype(jnp.float32))


@functools.partial(jax.jit, static_argnums=3)
def render_batch(
    keys: jax.Array, inst: Instances, look: Appearance, params: RenderParams
) -> Crop:
    """Vmapped ``render_one`` over a leading batch axis of keys, inst and look."""
    return jax.vmap(render_one, in_axes=(0, 0, 0, None))(keys, inst, look, params)


def instance_keys(key: jax.Array, index: np.ndarray) -> jax.Array:
    """Per-instance keys folded from global instance indices [N] (chunk-free)."""
    return jax.vmap(jax.random.fold_in, in_axes=(None, 0))(key, jnp.asarray(index))


def render_instances(
    key: jax.Array,
    inst: Instances,
    look: Appearance,
    params: RenderParams,
    chunk_size: int = 256,
    progress: Callable[[int], None] | None = None,
    view: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Renders N instances in fixed-size chunks (one compiled program).

    Args:
      key: render key; instance i uses ``fold_in(key, i)``, so results do not
        depend on the chunk size. View v > 0 of instance i uses
        ``fold_in(fold_in(key, i), v)``: the same item seen again, with its own
        camera position (crop centre), lighting, exposure and sensor noise.
      inst: N instances ([N]-leading arrays).
      look: F appearance rows; instance i uses row ``inst.food[i]``.
      params: static camera and noise settings.
      chunk_size: instances per compiled call (the last chunk is padded).
      progress: optional callback with the number of instances just finished.
      view: which view of every instance (0 is the view the networks train on).

    Returns:
      (rgbd [N, R, R, 4] float32, centre [N, 2] float32) as numpy arrays.
    """
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    num = int(np.shape(inst.food)[0])
    food = np.asarray(inst.food)
    if num and (food.min() < 0 or food.max() >= np.shape(look.base_rgb)[0]):
        raise ValueError("instance food index outside the appearance table")
    per_inst = Appearance(*(np.asarray(a)[food] for a in look))
    if int(view) < 0:
        raise ValueError(f"view must be >= 0, got {view}")
    keys = instance_keys(key, np.arange(num))
    if view:
        keys = jax.vmap(jax.random.fold_in, in_axes=(0, None))(keys, int(view))
    images, centres = [], []
    for start in range(0, num, chunk_size):
        stop = min(start + chunk_size, num)
        pad = np.minimum(np.arange(start, start + chunk_size), num - 1)
        sel = jax.tree.map(lambda a, idx=pad: jnp.asarray(np.asarray(a)[idx]), inst)
        crop = render_batch(
            keys[pad], sel, jax.tree.map(lambda a, idx=pad: a[idx], per_inst), params
        )
        images.append(np.asarray(crop.rgbd)[: stop - start])
        centres.append(np.asarray(crop.centre)[: stop - start])
        if progress is not None:
            progress(stop - start)
    res = params.resolution
    if not images:
        return np.zeros((0, res, res, 4), np.float32), np.zeros((0, 2), np.float32)
    return np.concatenate(images), np.concatenate(centres)
