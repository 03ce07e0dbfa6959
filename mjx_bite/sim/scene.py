"""MJCF scene (plate, background geoms, food, fork or arm), mjx.put_model and ids.

One model serves every food and background, so that a vmapped batch may mix
them: the food body carries one geom per shape class (the inactive ones are
shrunk to a point at the body centre, where they touch nothing), the plate is
a plane (MJX-JAX has no ellipsoid-box collision), the plate rim of the `wall`
background is a vertical plane beside the item on the side away from the
plate's centre, placed per rollout (parked far away otherwise), and the
`lettuce` background is a compliant leaf on the same plane: softer contact,
more grip, and a few mm of give that the tines can pierce into (so a thin item
on a leaf is skewered through, where the plate would stop the tips). All of
these are per-rollout fields, so no background or food needs a recompile.

Fork modes (structural, one compiled program each): ``"fork"`` is a dynamic
fork welded to a scripted mocap target (fast); ``"arm"`` is the JACO-like
revolute arm of ``arm.py`` tracking the same fork trajectory through
differential IK and joint servos.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import mujoco
import numpy as np
from mujoco import mjx

from mjx_bite.constants import BACKGROUNDS
from mjx_bite.sim import arm, backend, tines

FORK_MODES = ("fork", "arm")
FOOD_GEOMS = ("food_ellipsoid", "food_box", "food_capsule")  # index = shape class
FOOD_SITES = ("s1", "s1m", "s2", "s2m")
PARK = 5.0  # m, where the wall plane waits when the background has no rim
MAX_GIVE = 0.02  # m, deepest support the tines may pierce (below the tine length)
# the straight branches (food-side site, fork-side site) of each coupling
# tendon, in tines.TENDON_NAMES order; each branch carries the tendon's force
TENDON_BRANCHES = (
    (("food_c", "far_z"),),
    (("food_c", "far_x"),),
    (("food_c", "far_y"),),
    (("s1", "far_y"), ("s1m", "far_my")),
    (("s1", "far_z"), ("s1m", "far_pz")),
    (("s2", "far_z"), ("s2m", "far_pz")),
)


class SceneSpec(NamedTuple):
    """Structural (compile-time) scene settings."""

    mode: str = "fork"  # "fork" (welded fork) or "arm" (revolute arm)
    dt: float = 0.002  # s
    iterations: int = 10  # Newton iterations
    ls_iterations: int = 16
    # shape classes the food body carries a geom for; every class by default, so
    # one batch may mix them. A single class gives a faster program (on CPU the
    # two extra geoms' plate and rim collisions triple the cost of a step) for
    # batches of that class only.
    shapes: tuple[int, ...] = (0, 1, 2)
    # MJX implementation that steps the physics (backend.py): "jax" (the
    # default, any device) or "warp" (NVIDIA Warp; CUDA GPU or, slowly, CPU)
    backend: str = "jax"


class Background(NamedTuple):
    """Contact physics of one background (numpy, [] or small vectors)."""

    solref: tuple[float, float]  # contact time constant (s), damping ratio
    solimp: tuple[float, float, float]  # impedance d0, dwidth, width (m)
    friction_scale: float  # multiplies the item's plate friction
    wall: bool  # a rim beside the item blocks sliding away
    # m the fork can push its tips below the support's surface: 0 for the
    # glazed plate, a few mm for a leaf that the tines pierce
    give: float = 0.0


DEFAULT_BACKGROUNDS = {
    "isolated": Background((0.005, 1.0), (0.9, 0.95, 0.001), 1.0, False),
    "wall": Background((0.005, 1.0), (0.9, 0.95, 0.001), 1.0, True),
    # a leaf: a few mm of springy give; the item settles into it, and the
    # conforming leaf grips it better than the bare glazed plate (a softer
    # time constant than 0.012 s lets held items creep across the leaf)
    "lettuce": Background((0.012, 0.8), (0.6, 0.95, 0.003), 1.3, False, 0.004),
}


class Scene(NamedTuple):
    """A compiled scene: MuJoCo model, its MJX copy, and the ids rollouts need."""

    spec: SceneSpec
    mj_model: mujoco.MjModel
    model: mjx.Model
    food_body: int
    fork_body: int
    floor_geom: int
    wall_geom: int
    food_geoms: tuple[int, int, int]  # -1 for a class the scene does not carry
    food_sites: tuple[int, int, int, int]
    tendons: tuple[int, ...]
    food_qadr: int
    food_dadr: int
    fork_qadr: int  # -1 in arm mode
    mocap: int  # -1 in arm mode
    efc_tendon: int  # first constraint row of the tendon frictions
    # per branch of TENDON_BRANCHES: (tendon slot 0-5, food site, fork site)
    tendon_branches: tuple[tuple[int, int, int], ...] = ()
    # warp backend only: the unbatched Data every rollout starts from (MJX-Warp
    # allocates Data from the host model, never from a traced one); None on JAX
    data0: mjx.Data | None = None


def _fork_contents() -> str:
    tine_rows = "\n".join(
        f'<geom name="tine{i}" type="capsule" fromto="{x:.4f} 0 {-tines.TINE_LENGTH} '
        f'{x:.4f} 0 0" size="{tines.TINE_RADIUS}" mass="0.001" contype="0" '
        'conaffinity="0" rgba=".8 .8 .85 1"/>'
        for i, x in enumerate(tines.TINE_X)
    )
    far = tines.FAR
    base = -tines.TINE_LENGTH
    return f"""
      <geom name="handle" type="capsule" fromto="0 0 {base} 0 0 {base - 0.1}"
            size="0.004" mass="0.04" contype="0" conaffinity="0" rgba=".75 .75 .8 1"/>
      <geom name="neck" type="box" pos="0 0 {base - 0.002}" size="0.011 0.002 0.002"
            mass="0.002" contype="0" conaffinity="0" rgba=".75 .75 .8 1"/>
      {tine_rows}
      <site name="tcp" pos="0 0 0" size="0.002"/>
      <site name="far_z" pos="0 0 {-far}"/>
      <site name="far_pz" pos="0 0 {far}"/>
      <site name="far_x" pos="{far} 0 0"/>
      <site name="far_y" pos="0 {far} 0"/>
      <site name="far_my" pos="0 {-far} 0"/>"""


def _tendons_xml() -> str:
    attrs = (
        'frictionloss="1e-3" solreffriction="0.005 1" solimpfriction="0.99 0.999 0.001"'
    )

    def spatial(name, *pairs):
        body = '<pulley divisor="1"/>'.join(
            f'<site site="{a}"/><site site="{b}"/>' for a, b in pairs
        )
        return f'<spatial name="{name}" {attrs}>{body}</spatial>'

    rows = [
        spatial(name, *branches)
        for name, branches in zip(tines.TENDON_NAMES, TENDON_BRANCHES)
    ]
    return "<tendon>" + "\n".join(rows) + "</tendon>"


def build_xml(spec: SceneSpec) -> str:
    """MJCF text of the scene for one fork mode and solver setting."""
    if spec.mode not in FORK_MODES:
        raise ValueError(
            f"unknown fork mode {spec.mode!r}; expected one of {FORK_MODES}"
        )
    if spec.dt <= 0 or spec.iterations < 1 or spec.ls_iterations < 1:
        raise ValueError(f"bad solver settings in {spec}")
    shapes = tuple(spec.shapes)
    if (
        not shapes
        or any(c not in (0, 1, 2) for c in shapes)
        or len(set(shapes)) < len(shapes)
    ):
        raise ValueError(
            f"shapes must be distinct classes from (0, 1, 2), got {shapes}"
        )
    if spec.mode == "fork":
        fork = f"""
    <body name="target" mocap="true" pos="0 0 0.2"/>
    <body name="fork" pos="0 0 0.2">
      <freejoint name="fork_free"/>
      {_fork_contents()}
    </body>"""
        equality = (
            '<equality><weld body1="target" body2="fork" solref="0.004 1"/></equality>'
        )
        actuators = ""
    else:
        fork = arm.arm_xml(_fork_contents())
        equality = ""
        actuators = arm.actuator_xml()
    food_geom = 'condim="3" contype="1" conaffinity="1" friction="0.5 0.005 0.0001"'
    geoms = {
        0: f'<geom name="food_ellipsoid" type="ellipsoid" size="0.015 0.012 0.008" '
        f'material="food_mat" {food_geom}/>',
        1: f'<geom name="food_box" type="box" size="0.0001 0.0001 0.0001" '
        f'material="food_mat" {food_geom}/>',
        2: f'<geom name="food_capsule" type="capsule" size="0.0001 0.0001" '
        f'quat="0.70710678 0 0.70710678 0" material="food_mat" {food_geom}/>',
    }
    food_geoms = "\n      ".join(geoms[c] for c in sorted(shapes))
    return f"""
<mujoco model="mjx_bite_skewer_{spec.mode}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{spec.dt}" iterations="{spec.iterations}"
          ls_iterations="{spec.ls_iterations}" integrator="implicitfast"
          solver="Newton" cone="pyramidal">
    <flag eulerdamp="disable"/>
  </option>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset>
    <material name="plate_mat" rgba=".92 .92 .95 1"/>
    <material name="food_mat" rgba=".95 .7 .3 1"/>
  </asset>
  <worldbody>
    <light pos="0 -0.3 0.8" dir="0 0.3 -1" directional="true"/>
    <camera name="side" pos="0.0 -0.22 0.12" xyaxes="1 0 0 0 0.45 0.9"/>
    <!-- priority: the plate's and the rim's own contact parameters are used
         (set per rollout), and rim contacts are frictionless (condim 1: one
         constraint row per contact instead of four) -->
    <geom name="floor" type="plane" size="0.15 0.15 0.01" material="plate_mat"
          contype="1" conaffinity="1" priority="1" condim="3"
          friction="0.5 0.005 0.0001" solref="0.005 1"/>
    <geom name="wall" type="plane" pos="0 0 {PARK}" size="0.03 0.03 0.01"
          rgba=".8 .8 .9 .5" contype="1" conaffinity="1" priority="1" condim="1"
          solref="0.005 1"/>
    {fork}
    <body name="food" pos="0 0 0.01">
      <freejoint name="food_free"/>
      <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
      {food_geoms}
      <site name="food_c" pos="0 0 0"/>
      <site name="s1" pos="{tines.ROT_LEVER} 0 0"/>
      <site name="s1m" pos="{-tines.ROT_LEVER} 0 0"/>
      <site name="s2" pos="0 {tines.ROT_LEVER} 0"/>
      <site name="s2m" pos="0 {-tines.ROT_LEVER} 0"/>
    </body>
  </worldbody>
  {equality}
  {_tendons_xml()}
  {actuators}
</mujoco>"""


def make_scene(spec: SceneSpec = SceneSpec(), max_worlds: int = 256) -> Scene:
    """Compiles the scene and copies it to MJX on the spec's backend.

    Args:
      spec: fork mode, solver settings and physics backend.
      max_worlds: warp backend only: the most rollouts one call steps at once
        (its contact buffer is shared by all of them).

    Returns:
      A Scene with the MuJoCo and MJX models and the body/geom/site/tendon ids.
    """
    backend.check_backend(spec.backend)
    mj_model = mujoco.MjModel.from_xml_string(build_xml(spec))
    model = backend.put_model(mj_model, spec.backend)
    data0 = None
    if spec.backend == "warp":
        data0 = backend.warp_data(mj_model, max_worlds)
    food_jnt = mj_model.joint("food_free").id
    fork_mode = spec.mode == "fork"
    fork_qadr = (
        int(mj_model.jnt_qposadr[mj_model.joint("fork_free").id]) if fork_mode else -1
    )
    mocap = int(mj_model.body_mocapid[mj_model.body("target").id]) if fork_mode else -1
    return Scene(
        spec=spec,
        mj_model=mj_model,
        model=model,
        food_body=mj_model.body("food").id,
        fork_body=mj_model.body("fork").id,
        floor_geom=mj_model.geom("floor").id,
        wall_geom=mj_model.geom("wall").id,
        food_geoms=tuple(
            mj_model.geom(n).id if c in spec.shapes else -1
            for c, n in enumerate(FOOD_GEOMS)
        ),
        food_sites=tuple(mj_model.site(n).id for n in FOOD_SITES),
        tendons=tuple(mj_model.tendon(n).id for n in tines.TENDON_NAMES),
        food_qadr=int(mj_model.jnt_qposadr[food_jnt]),
        food_dadr=int(mj_model.jnt_dofadr[food_jnt]),
        fork_qadr=fork_qadr,
        mocap=mocap,
        efc_tendon=6 if fork_mode else 0,  # weld rows come first in MJX's layout
        tendon_branches=tuple(
            (k, mj_model.site(a).id, mj_model.site(b).id)
            for k, branches in enumerate(TENDON_BRANCHES)
            for a, b in branches
        ),
        data0=data0,
    )


def _require_exactly(what: str, got, want) -> None:
    """Raises ValueError naming the missing and unknown keys of `got`."""
    missing, unknown = sorted(set(want) - set(got)), sorted(set(got) - set(want))
    if missing or unknown:
        raise ValueError(
            f"{what} must be exactly {tuple(want)}: "
            f"missing {missing}, unknown {unknown}"
        )


def make_backgrounds(entries: Mapping[str, Mapping]) -> dict[str, Background]:
    """Validated Backgrounds from plain dicts (e.g. `config.background_physics`).

    Args:
      entries: background name -> Background fields; every name of BACKGROUNDS
        and no other, each with every field.

    Returns:
      name -> Background, in BACKGROUNDS order.
    """
    _require_exactly("background_physics", entries, BACKGROUNDS)
    out = {}
    for name in BACKGROUNDS:
        entry = dict(entries[name])
        _require_exactly(f"background {name!r}: fields", entry, Background._fields)
        solref = tuple(float(v) for v in entry["solref"])
        solimp = tuple(float(v) for v in entry["solimp"])
        friction_scale, give = float(entry["friction_scale"]), float(entry["give"])
        problems = []
        if len(solref) != 2 or min(solref) <= 0.0:
            problems.append(f"solref {solref} must be (time constant > 0, damping > 0)")
        if len(solimp) != 3 or not (
            0.0 < solimp[0] < 1.0 and 0.0 < solimp[1] < 1.0 and solimp[2] > 0.0
        ):
            problems.append(
                f"solimp {solimp} must be (d0, dwidth in (0, 1), width > 0)"
            )
        if not friction_scale > 0.0:
            problems.append(f"friction_scale {friction_scale} must be > 0")
        if not 0.0 <= give <= MAX_GIVE:
            problems.append(f"give {give} must be in [0, {MAX_GIVE}] m")
        if problems:
            raise ValueError(f"background {name!r}: " + "; ".join(problems))
        wall = bool(entry["wall"])
        out[name] = Background(solref, solimp, friction_scale, wall, give)
    return out


def background_arrays(backgrounds: dict[str, Background] | None = None) -> dict:
    """Stacks background physics into [3, ...] numpy arrays (BACKGROUNDS order)."""
    bgs = DEFAULT_BACKGROUNDS if backgrounds is None else backgrounds
    missing = [b for b in BACKGROUNDS if b not in bgs]
    if missing:
        raise ValueError(f"background physics missing for {missing}")
    rows = [bgs[b] for b in BACKGROUNDS]
    return {
        "solref": np.array([r.solref for r in rows], np.float32),
        "solimp": np.array([r.solimp for r in rows], np.float32),
        "friction_scale": np.array([r.friction_scale for r in rows], np.float32),
        "wall": np.array([r.wall for r in rows], np.bool_),
        "give": np.array([r.give for r in rows], np.float32),
    }
