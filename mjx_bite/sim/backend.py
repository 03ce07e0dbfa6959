"""Physics backends: MJX's JAX implementation (the default) or NVIDIA Warp.

MJX 3.17 runs the same ``mjx.step`` on either implementation, chosen by
``mjx.put_model(..., impl=...)``. Four things differ for this model, and the
helpers here handle them (docs/warp_backend.md has how each was found):

- Warp computes the world poses of world-body geoms once, in ``make_data``,
  and never again, so the per-rollout rim plane is placed in the Data
  (``place_static_geoms``);
- its broadphase culls by ``geom_rbound``/``geom_aabb``, so the resized food
  geoms get them too (``bounds``; MJX-JAX tests every pair);
- its constraint rows are appended per step (atomic counters: on a GPU the
  order within a type is not fixed, and rows past a world's ``nefc`` are
  stale), so the tendon friction forces are read by (row type, tendon id)
  (``tendon_friction_forces``), not by row position as on JAX;
- its Data is made from the host model (``make_data`` rejects a traced one),
  with one contact buffer for all worlds of a vmapped call (``warp_data``),
  whose implementation fields never gain a batch axis (``batched_like``).

The warp backend needs the optional extra (``pip install -e ".[warp]"``):
``warp-lang`` and ``mujoco-warp`` 3.17.0. MJX imports its own copy of the
MuJoCo Warp kernels; warp-lang is the compiler they need.
"""

from __future__ import annotations

import contextlib
import io

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx

BACKENDS = ("jax", "warp")
WARP_INSTALL = 'pip install -e ".[warp]"  (warp-lang and mujoco-warp==3.17.0)'
# contacts one world can hold: plate and rim planes against up to three food
# geoms (a box touches a plane at up to 4 points); the tines do not collide
CONTACTS_PER_WORLD = 16
# constraint rows one world can hold: the weld (6), six tendon frictions,
# pyramidal contacts (4 rows each at condim 3) and the arm's joint limits
ROWS_PER_WORLD = 128
_FRICTION_TENDON = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON)


def warp_status() -> str | None:
    """None when MJX can run on Warp here, else why it cannot."""
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        from mujoco.mjx import warp as mjx_warp
    if not mjx_warp.WARP_INSTALLED:
        reason = printed.getvalue().strip() or "the package warp-lang is missing"
        return f"warp is not importable ({reason})"
    if mjx_warp.mujoco_warp is None:
        return "mujoco_warp is not importable"
    return None


def check_backend(name: str) -> str:
    """name, or a ValueError naming the problem (unknown, or Warp missing)."""
    if name not in BACKENDS:
        raise ValueError(f"backend {name!r}: expected one of {BACKENDS}")
    if name == "warp":
        problem = warp_status()
        if problem is not None:
            raise ValueError(
                f"backend 'warp': {problem}; install the extra: {WARP_INSTALL}"
            )
    return name


def put_model(mj_model: mujoco.MjModel, backend: str) -> mjx.Model:
    """The MJX model of `mj_model` on the chosen implementation."""
    with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
        if backend == "jax":
            return mjx.put_model(mj_model)
        model = mjx.put_model(mj_model, impl=check_backend(backend))
    # Warp prints a line whenever a step uses all its solver or line-search
    # iterations (the configured budgets), which MJX-JAX does silently at the
    # same limits; contact and constraint buffer overflows stay reported
    from mujoco.mjx.third_party.mujoco_warp import OverflowType

    opt = model.opt._impl
    budgets = int(OverflowType.ITERATIONS) | int(OverflowType.LS_ITERATIONS)
    quiet = opt.replace(warn_overflow=int(opt.warn_overflow) & ~budgets)
    return model.replace(opt=model.opt.replace(_impl=quiet))


def warp_data(mj_model: mujoco.MjModel, max_worlds: int) -> mjx.Data:
    """Unbatched MJX-Warp Data whose contact buffer holds `max_worlds` worlds."""
    if max_worlds < 1:
        raise ValueError(f"max_worlds must be >= 1, got {max_worlds}")
    with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
        return mjx.make_data(
            mj_model,
            impl="warp",
            naconmax=CONTACTS_PER_WORLD * int(max_worlds),
            njmax=ROWS_PER_WORLD,
        )


def tendon_friction_forces(d: mjx.Data, tendons: jax.Array) -> jax.Array:
    """Constraint forces [T] of the friction rows of `tendons` [T] in Warp Data.

    A row counts when it is live (below the world's nefc), of type tendon
    friction and belongs to the tendon; each tendon with frictionloss > 0 has
    exactly one such row.
    """
    impl = d._impl
    rows = jnp.arange(impl.efc__type.shape[-1])
    match = (
        (rows < impl.nefc)[None, :]
        & (impl.efc__type == _FRICTION_TENDON)[None, :]
        & (impl.efc__id[None, :] == tendons[:, None])
    )
    return jnp.sum(jnp.where(match, impl.efc__force[None, :], 0.0), axis=1)


def bounds(shape_class: int, size: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Bounding radius [] and local half-extent [3] of a food geom of `size` [3].

    MJX-Warp's broadphase reads both from the model (MJX-JAX tests every pair),
    so a geom resized per rollout needs them too. Classes: 0 ellipsoid, 1 box,
    2 capsule (size = radius, half-length; its axis is local z).
    """
    if shape_class == 0:
        return jnp.max(size), size
    if shape_class == 1:
        return jnp.linalg.norm(size), size
    radius, half = size[0], size[1]
    return radius + half, jnp.stack([radius, radius, radius + half])


def _quat_to_mat(q: jax.Array) -> jax.Array:
    """[3, 3] rotation of the unit quaternion q [4] (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.stack(
        [
            jnp.stack(
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)]
            ),
            jnp.stack(
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)]
            ),
            jnp.stack(
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]
            ),
        ]
    )


def place_static_geoms(m: mjx.Model, d: mjx.Data, geoms: tuple[int, ...]) -> mjx.Data:
    """Warp Data with the world poses of world-body `geoms` taken from the model.

    MJX-Warp treats geoms of the world body as static: their geom_xpos and
    geom_xmat are computed once, when the Data is made, and kinematics never
    updates them, so a per-rollout geom_pos or geom_quat (the plate's rim) would
    be ignored. The world body sits at the origin, so the pose is the model's.
    """
    idx = jnp.asarray(geoms)
    mats = jax.vmap(_quat_to_mat)(m.geom_quat[idx])
    return d.replace(
        geom_xpos=d.geom_xpos.at[idx].set(m.geom_pos[idx]),
        geom_xmat=d.geom_xmat.at[idx].set(mats),
    )


def batched_like(carry, like: jax.Array, on_warp: bool = False):
    """A rollout's scan carry (data in `.data`), batched under vmap wherever
    `like` is.

    lax.scan's batching rule traces its body again whenever a carry that starts
    unbatched (a zero, an empty field of make_data) comes out batched; for the
    physics step that is a second trace of all of MJX. Starting every leaf
    batched makes one trace enough: 30% less time to trace a rollout program.
    On Warp the Data's implementation fields stay as they are: its contact
    buffer holds every world's contacts and must not gain a batch axis.
    """
    same = like == like  # False only for NaN, where the select returns x too

    def batch(tree):
        return jax.tree.map(lambda x: jnp.where(same, x, x), tree)

    if not on_warp:
        return batch(carry)
    impl = carry.data._impl
    out = batch(carry._replace(data=carry.data.replace(_impl=None)))
    return out._replace(data=out.data.replace(_impl=impl))
