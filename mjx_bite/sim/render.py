"""Headless kinematic pictures of recorded attempts (matplotlib; no OpenGL needed).

MuJoCo's OpenGL renderer needs EGL or OSMesa, which headless CI machines
often lack, so pictures are drawn from the recorded poses instead: a side
view in the vertical plane of the fork's tilt (horizontal axis = the
direction the tilted tines push), with the plate, the rim where it crosses
that plane, the item's primitive and the fork.
"""

from __future__ import annotations

import copy
import io

import mujoco
import numpy as np

from mjx_bite.sim import tines

_FOOD_COLOR = "#f0a040"
_FORK_COLOR = "#555566"


def _unit_sphere(n: int = 24) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2))
    return np.stack(
        [np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], -1
    ).reshape(-1, 3)


def _geom_points(kind: int, size: np.ndarray) -> np.ndarray:
    """Surface points [P, 3] of a primitive in its own frame."""
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return corners * size[None, :]
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        s = _unit_sphere() * size[0]
        return np.concatenate([s + [0, 0, size[1]], s - [0, 0, size[1]]])
    return _unit_sphere() * size[None, :]


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull polygon of 2-D points (monotone chain)."""
    pts = sorted(map(tuple, np.round(points, 7)))
    if len(pts) < 3:
        return np.array(pts)

    def half(seq):
        out = []
        for p in seq:
            while (
                len(out) >= 2
                and np.cross(np.subtract(out[-1], out[-2]), np.subtract(p, out[-2]))
                <= 0
            ):
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def pose_model(mj_model: mujoco.MjModel, trace, index: int):
    """(model, data) at sample `index` of an unbatched numpy Trace."""
    m = copy.copy(mj_model)
    m.geom_size[:] = np.asarray(trace.geom_size)
    m.geom_pos[:] = np.asarray(trace.geom_pos)
    m.geom_quat[:] = np.asarray(trace.geom_quat)
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(trace.qpos[index])
    mujoco.mj_kinematics(m, d)
    return m, d


def draw(ax, mj_model: mujoco.MjModel, trace, index: int, title: str = "") -> None:
    """Draws the side view of sample `index` of one attempt on a matplotlib axis."""
    m, d = pose_model(mj_model, trace, index)
    fork = m.body("fork").id
    rot = d.xmat[fork].reshape(3, 3)
    push = rot[:, 2].copy()
    push[2] = 0.0
    if np.linalg.norm(push) < 1e-6:  # vertical fork: view across the tine row
        push = np.cross(rot[:, 0], [0.0, 0.0, 1.0])
    push /= np.linalg.norm(push)
    food = m.body("food").id
    origin = d.xpos[food].copy()
    origin[2] = 0.0

    def project(p):
        rel = np.atleast_2d(p) - origin
        return np.stack([rel @ push, rel[:, 2]], -1) * 1000.0  # mm

    ax.axhline(0.0, color="#999999", lw=2)
    # the rim plane where it crosses the view plane (not drawn when the rim
    # runs nearly parallel to the view)
    wall = m.geom("wall").id
    normal = d.geom_xmat[wall].reshape(3, 3)[:, 2]
    facing = push @ normal
    if abs(facing) > 0.2:
        wall_x = 1000.0 * ((d.geom_xpos[wall] - origin) @ normal) / facing
        if abs(wall_x) < 60:
            ax.plot([wall_x, wall_x], [0, 25], color="#8888aa", lw=3)
    for g in range(m.ngeom):
        if m.geom_bodyid[g] != food or m.geom_size[g, 0] < 1e-3:
            continue
        pts = _geom_points(m.geom_type[g], m.geom_size[g])
        world = pts @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
        poly = _hull(project(world))
        ax.fill(poly[:, 0], poly[:, 1], color=_FOOD_COLOR, alpha=0.85, lw=0)
    for x in tines.TINE_X:
        seg = np.array([[x, 0, -tines.TINE_LENGTH], [x, 0, 0.0]]) @ rot.T + d.xpos[fork]
        p = project(seg)
        ax.plot(p[:, 0], p[:, 1], color=_FORK_COLOR, lw=1.2)
    handle = np.array([[0, 0, -tines.TINE_LENGTH], [0, 0, -tines.TINE_LENGTH - 0.1]])
    p = project(handle @ rot.T + d.xpos[fork])
    ax.plot(p[:, 0], p[:, 1], color=_FORK_COLOR, lw=3)
    ax.set_xlim(-40, 40)
    ax.set_ylim(-5, 90)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)


def animation_frames(mj_model, traces, titles, stride: int = 2) -> list[np.ndarray]:
    """RGB frames [H, W, 3] of several attempts side by side (one panel each).

    Args:
      mj_model: the scene's MuJoCo model.
      traces: list of unbatched numpy Traces.
      titles: one title per trace.
      stride: draw every stride-th sample.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = min(3, len(traces))
    rows = -(-len(traces) // cols)
    frames = []
    num = np.asarray(traces[0].qpos).shape[0]
    for k in range(0, num, stride):
        fig, axes = plt.subplots(rows, cols, figsize=(3 * cols, 3 * rows), dpi=70)
        for ax, trace, title in zip(np.ravel(axes), traces, titles):
            draw(ax, mj_model, trace, k, title)
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        plt.close(fig)
        import imageio.v3 as iio

        frames.append(iio.imread(buf.getvalue())[..., :3])
    return frames
