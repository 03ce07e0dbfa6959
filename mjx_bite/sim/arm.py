"""JACO-like 6-DoF revolute arm: MJCF fragment, kinematics and differential IK in JAX.

Joint layout (an anthropomorphic arm with a spherical wrist; link lengths of
a Kinova JACO 2: base-to-shoulder 0.2755 m, upper arm 0.41 m, forearm plus the
two wrist offsets 0.2073 + 2 * 0.0741 m, hand plus fork to the tine tips
0.16 + 0.12 m):

    base -Rz(q1)- D1 -Ry(q2)- D2 -Ry(q3)-Rz(q4)- L_FOREARM -Ry(q5)-Rz(q6)- L_TOOL - fork

At q = 0 the arm points straight up. The fork frame has +z along the tines
(towards the tips) and its origin at the tips' centre, as in ``tines``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from mjx_bite.sim.rotations import rot_y, rot_z

D1 = 0.2755
D2 = 0.41
L_FOREARM = 0.2073 + 2 * 0.0741
L_TOOL = 0.16 + 0.12
BASE_POS = (-0.55, -0.10, -0.05)  # arm base beside the table, keeps the wrist bent
NUM_JOINTS = 6
# joint-space servo gains (position kp in N m/rad, velocity kv in N m s/rad)
KP = (3000.0, 3000.0, 2000.0, 300.0, 300.0, 150.0)
KV = (120.0, 120.0, 80.0, 8.0, 8.0, 4.0)
ARMATURE = (0.05, 0.05, 0.05, 0.01, 0.01, 0.01)
IK_DAMPING = 1e-3  # damped least squares lambda (m / rad)


class Kinematics(NamedTuple):
    """Forward kinematics of one configuration."""

    pos: jax.Array  # [3] fork frame origin (tine tips' centre), world
    rot: jax.Array  # [3, 3] fork frame rotation, world
    axes: jax.Array  # [6, 3] joint axes, world
    origins: jax.Array  # [6, 3] points on the joint axes, world


def forward_kinematics(q: jax.Array) -> Kinematics:
    """Fork pose and joint axes for joint angles q [6] (rad)."""
    ez = jnp.array([0.0, 0.0, 1.0])
    base = jnp.asarray(BASE_POS, jnp.float32)
    rots = [rot_z(q[0])]
    p_shoulder = base + jnp.array([0.0, 0.0, D1])
    r2 = rots[0] @ rot_y(q[1])
    p_elbow = p_shoulder + r2 @ (D2 * ez)
    r3 = r2 @ rot_y(q[2])
    r4 = r3 @ rot_z(q[3])
    p_wrist = p_elbow + r4 @ (L_FOREARM * ez)
    r5 = r4 @ rot_y(q[4])
    r6 = r5 @ rot_z(q[5])
    pos = p_wrist + r6 @ (L_TOOL * ez)
    ey = jnp.array([0.0, 1.0, 0.0])
    axes = jnp.stack([ez, rots[0] @ ey, r2 @ ey, r3 @ ez, r4 @ ey, r5 @ ez])
    origins = jnp.stack([base, p_shoulder, p_elbow, p_elbow, p_wrist, p_wrist])
    return Kinematics(pos=pos, rot=r6, axes=axes, origins=origins)


def jacobian(kin: Kinematics) -> jax.Array:
    """Geometric Jacobian [6, 6] (rows: linear then angular velocity)."""
    lin = jnp.cross(kin.axes, kin.pos[None, :] - kin.origins)
    return jnp.concatenate([lin.T, kin.axes.T], axis=0)


def rotation_error(rot_des: jax.Array, rot: jax.Array) -> jax.Array:
    """Rotation vector [3] taking rot to rot_des (world frame, small-angle safe)."""
    r = rot_des @ rot.T
    vee = 0.5 * jnp.stack([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    cos = jnp.clip(0.5 * (jnp.trace(r) - 1.0), -1.0, 1.0)
    sin = jnp.linalg.norm(vee)
    angle = jnp.arctan2(sin, cos)
    return vee * angle / jnp.maximum(sin, 1e-9)


def inverse_kinematics(pos: jax.Array, rot: jax.Array) -> jax.Array:
    """Analytic IK (elbow up, wrist bent forward) for a fork pose.

    Args:
      pos: [3] desired fork origin (tine tips' centre), world.
      rot: [3, 3] desired fork rotation, world.

    Returns:
      [6] joint angles (rad).
    """
    base = jnp.asarray(BASE_POS, jnp.float32)
    wrist = pos - rot[:, 2] * L_TOOL - base
    q1 = jnp.arctan2(wrist[1], wrist[0])
    r = jnp.sqrt(wrist[0] ** 2 + wrist[1] ** 2)
    h = wrist[2] - D1
    cos3 = (r * r + h * h - D2 * D2 - L_FOREARM**2) / (2.0 * D2 * L_FOREARM)
    q3 = jnp.arccos(jnp.clip(cos3, -1.0, 1.0))
    # angle from vertical of the shoulder->wrist line, minus the elbow's share
    q2 = jnp.arctan2(r, h) - jnp.arctan2(
        L_FOREARM * jnp.sin(q3), D2 + L_FOREARM * jnp.cos(q3)
    )
    r3 = rot_z(q1) @ rot_y(q2 + q3)
    w = r3.T @ rot  # = Rz(q4) Ry(q5) Rz(q6)
    q5 = jnp.arccos(jnp.clip(w[2, 2], -1.0, 1.0))
    q4 = jnp.arctan2(w[1, 2], w[0, 2])
    q6 = jnp.arctan2(w[2, 1], -w[2, 0])
    return jnp.stack([q1, q2, q3, q4, q5, q6])


def ik_step(q_ref: jax.Array, pos: jax.Array, rot: jax.Array) -> jax.Array:
    """One damped-least-squares differential IK step towards a fork pose.

    Args:
      q_ref: [6] current reference joint angles.
      pos, rot: [3], [3, 3] desired fork pose.

    Returns:
      [6] joint increment dq.
    """
    kin = forward_kinematics(q_ref)
    err = jnp.concatenate([pos - kin.pos, rotation_error(rot, kin.rot)])
    jac = jacobian(kin)
    gram = jac @ jac.T + IK_DAMPING**2 * jnp.eye(6)
    return jac.T @ jnp.linalg.solve(gram, err)


# One row per arm body, base to hand: name, position in the parent's frame (None:
# at the parent's origin), joint axis, inertial (centre of mass along z in m, mass
# in kg, diagonal inertia in kg m^2), visual capsule along z (length, radius in m).
_BODIES = (
    ("arm_base", BASE_POS, "0 0 1", (D1 / 2, 0.8, 0.005), (D1, 0.04)),
    ("arm_upper", (0, 0, D1), "0 1 0", (D2 / 2, 0.9, 0.015), (D2, 0.035)),
    ("arm_fore", (0, 0, D2), "0 1 0", (0.0, 0.1, 0.0005), None),
    ("arm_fore_roll", None, "0 0 1", (L_FOREARM / 2, 0.6, 0.006), (L_FOREARM, 0.03)),
    ("arm_wrist", (0, 0, L_FOREARM), "0 1 0", (0.0, 0.3, 0.001), None),
    ("arm_hand", None, "0 0 1", (0.08, 0.4, 0.001), (0.16, 0.03)),
)


def arm_xml(fork_contents: str) -> str:
    """MJCF bodies of the arm, with the fork body (``fork_contents``) at the end."""
    vis = 'contype="0" conaffinity="0" rgba=".25 .25 .3 1"'
    lines = []
    for n, (name, pos, axis, (c, m, i), capsule) in enumerate(_BODIES, start=1):
        pad = "  " * (n + 1)  # each body nests in the one before
        at = f' pos="{" ".join(map(str, pos))}"' if pos else ""
        lines += [
            f'{pad}<body name="{name}"{at} gravcomp="1">',
            f'{pad}  <joint name="j{n}" type="hinge" axis="{axis}" '
            f'armature="{ARMATURE[n - 1]}" damping="0.1"/>',
            f'{pad}  <inertial pos="0 0 {c}" mass="{m}" diaginertia="{i} {i} {i}"/>',
        ]
        if capsule is not None:
            length, radius = capsule
            lines.append(
                f'{pad}  <geom type="capsule" fromto="0 0 0 0 0 {length}" '
                f'size="{radius}" {vis}/>'
            )
    pad = "  " * (len(_BODIES) + 2)
    lines += [
        f'{pad}<body name="fork" pos="0 0 {L_TOOL}" gravcomp="1">',
        f"{pad}  {fork_contents}",
        f"{pad}</body>",
    ]
    lines += ["  " * (n + 1) + "</body>" for n in range(len(_BODIES), 0, -1)]
    return "\n" + "\n".join(lines)


def actuator_xml() -> str:
    """Position servos (kp) plus velocity servos (kv) on the six joints."""
    rows = []
    for n in range(1, NUM_JOINTS + 1):
        rows.append(f'<position name="p{n}" joint="j{n}" kp="{KP[n - 1]}"/>')
    for n in range(1, NUM_JOINTS + 1):
        rows.append(f'<velocity name="v{n}" joint="j{n}" kv="{KV[n - 1]}"/>')
    return "<actuator>" + "\n".join(rows) + "</actuator>"
