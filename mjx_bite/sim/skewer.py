"""One skewering attempt as one lax.scan over MJX physics steps.

``make_attempt(scene, params)`` returns ``attempt(key, instance, action) ->
Outcome`` for ONE attempt (no batch axis; jittable and vmappable over all
three arguments). Items of every shape class and background share the same
compiled program: everything that differs between them is a Model field set
inside the function.

Success comes out of the dynamics only: at the end of the episode the item's
centre must be at least half the lift above where it started and still carry
embedded tines.

Two controllers move the fork (``SimParams.controller``; see controller.py):
the scripted position-controlled insertion to a set depth (None) and the
robot's until-touch controller, which stops the insertion when the simulated
wrist sensor (sensor.py) trips. Either way the haptic trace is that sensor's
reading.

An item that ends up more than LOST_DISTANCE from the fork's tips (squeezed out
sideways by the cutting force, say) is off the fork for good: from then on it
is held still where it was lost while the fork goes on with its trajectory.
That cannot change an outcome (such an item fails), and it keeps an ejected
item from flying into contacts the solver cannot resolve, where it would turn
the rollout into NaN.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjx_bite.sim import actions, arm, backend, sensor, tines
from mjx_bite.sim import controller as controller_lib
from mjx_bite.sim import scene as scene_lib
from mjx_bite.sim.attempt_result import Outcome, Trace
from mjx_bite.sim.instance import instance_model
from mjx_bite.sim.randomize import Instances

# Bump whenever the tine model, the rollout or the instance sampling changes
# what an attempt returns: it is part of every outcome-table cache key (6: no
# full forward before the first step; 7: the haptic trace is the wrist sensor's
# reading, sensor.py, and attempts report its peaks).
MODEL_REVISION = 7
NUM_HAPTIC = 64  # samples of the haptic trace
EPISODE_TIME = 1.15  # s
SUCCESS_LIFT = 0.5 * actions.LIFT  # m the item's centre must rise
ADVANCE_SPEED = 2e-3  # m/s, scale of the "tines advancing into the food" switch
LOST_DISTANCE = 0.1  # m between item centre and tips: the item is off the fork


TIP_RESISTANCE = ("axial", "path")  # see tines.limits: along the tines / the path


class SimParams(NamedTuple):
    """Non-structural simulation settings closed over by an attempt."""

    backgrounds: dict  # scene.background_arrays(...) (numpy [3, ...])
    noise: actions.NoiseScale = actions.NoiseScale()
    episode_time: float | None = None  # s; None: the controller's (episode_length)
    # "axial": the tips' cutting resistance acts along the tines (the calibrated
    # model); "path": against the insertion path (a model variant, see tines)
    tip_resistance: str = "axial"
    # None: the position-controlled insertion; a controller.Controller: the
    # robot's until-touch insertion (episode_time then defaults to the one
    # controller.episode_time gives)
    controller: controller_lib.Controller | None = None


def episode_length(params: SimParams) -> float:
    """Episode length (s) of an attempt under `params`."""
    if params.episode_time is not None:
        return float(params.episode_time)
    if params.controller is None:
        return EPISODE_TIME
    return controller_lib.episode_time(params.controller)


def success_lift(params: SimParams) -> float:
    """Rise (m) of the item's centre that counts as lifted: half the lift."""
    lift = actions.LIFT if params.controller is None else params.controller.lift
    return 0.5 * lift


def check_tip_resistance(value: str) -> str:
    """value, or a ValueError naming the allowed ones."""
    if value not in TIP_RESISTANCE:
        raise ValueError(f"tip_resistance {value!r}: expected one of {TIP_RESISTANCE}")
    return value


class _Carry(NamedTuple):
    data: mjx.Data
    q_ref: jax.Array  # [6] IK reference joints (unused in fork mode)
    lateral_slip: jax.Array  # [] m, lateral tine travel through the flesh
    peak_axial: jax.Array
    depth: jax.Array
    slip: jax.Array
    nan: jax.Array  # [] bool
    lost: jax.Array  # [] bool, the item left the fork for good
    t: jax.Array  # [] s
    ctrl: controller_lib.State  # until-touch state (unused under position control)
    target: jax.Array  # [3] the tips' commanded position
    peak_force: jax.Array  # [] N
    peak_torque: jax.Array  # [] Nm


def steps_per_sample(dt: float, episode_time: float = EPISODE_TIME) -> int:
    """Physics steps between haptic samples (the episode is NUM_HAPTIC of them)."""
    return max(1, int(round(episode_time / (NUM_HAPTIC * dt))))


def steps_per_attempt(dt: float, params: SimParams) -> int:
    """Physics steps of one attempt (the judging wait's coarser ones counted)."""
    inner = steps_per_sample(dt, episode_length(params))
    ctrl, schedule = params.controller, None
    if ctrl is not None:
        schedule = controller_lib.sample_schedule(ctrl, dt, inner, NUM_HAPTIC)
    return NUM_HAPTIC * inner if schedule is None else int(schedule[1].sum())


def _embedded(scn: scene_lib.Scene, inst: Instances, d) -> tuple[jax.Array, jax.Array]:
    """Embedded tine lengths [4] and tip-inside flags [4] in the current data."""
    return tines.embedded_lengths(
        inst.shape,
        inst.half_size,
        d.xpos[scn.fork_body],
        d.xmat[scn.fork_body],
        d.xpos[scn.food_body],
        d.xmat[scn.food_body],
    )


def _mjx(fn, *args):
    """Calls an MJX function with the numpy promotion rules it was written for."""
    with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
        return fn(*args)


def _loop_steps(step, c, dt: jax.Array, count: jax.Array):
    """`count` steps (c, dt) -> (c, wrench [6]) at timestep dt: (c, mean wrench).

    A loop rather than a scan so that samples of different step counts share one
    copy of the physics in the program; dt and count are unbatched, so every
    rollout of a vmapped batch runs the same steps.
    """

    def body(_, acc):
        c, wrench = step(acc[0], dt)
        return c, acc[1] + wrench

    c, total = jax.lax.fori_loop(0, count, body, (c, jnp.zeros(6)))
    return c, total / count.astype(jnp.float32)


def make_attempt(
    scn: scene_lib.Scene,
    params: SimParams,
    with_trace: bool = False,
    food_names: tuple[str, ...] | None = None,
):
    """Builds the single-attempt function for a scene.

    Args:
      scn: the compiled scene (its fork mode is a structural choice).
      params: backgrounds, execution-noise scale, episode length, controller.
      with_trace: also return the Trace.
      food_names: names of the instances' food indices; needed when the
        controller has per-food force thresholds.

    Returns:
      attempt(key, instance, action) -> Outcome, where key is a PRNG key
      (execution noise), instance an unbatched Instances (see
      randomize.take) and action an int32 [] action index. With with_trace
      it returns (Outcome, Trace).
    """
    dt = float(scn.spec.dt)
    inner = steps_per_sample(dt, episode_length(params))
    ctrl = params.controller
    lift_ok = success_lift(params)
    schedule = None  # every sample `inner` steps of dt (else the wait's coarser)
    if ctrl is not None:
        controller_lib.check_controller(ctrl)
        schedule = controller_lib.sample_schedule(ctrl, dt, inner, NUM_HAPTIC)
        if ctrl.food_force and food_names is None:
            raise ValueError("per-food force thresholds need make_attempt(food_names)")
        limits = (
            jnp.asarray(controller_lib.force_thresholds(ctrl, food_names))
            if food_names is not None
            else jnp.asarray([ctrl.force], jnp.float32)
        )
    branches = scn.tendon_branches
    arm_mode = scn.spec.mode == "arm"
    ten = jnp.asarray(scn.tendons)
    fq, fv = scn.food_qadr, scn.food_dadr
    row = scn.efc_tendon
    along_path = check_tip_resistance(params.tip_resistance) == "path"
    on_warp = scn.spec.backend == "warp"
    statics = (scn.floor_geom, scn.wall_geom)

    def attempt(key: jax.Array, inst: Instances, action: jax.Array) -> Outcome:
        noise = actions.sample_noise(key, params.noise)
        z0 = inst.half_size[2]
        give = jnp.asarray(params.backgrounds["give"])[inst.background]
        p = actions.plan(action, inst.xy, inst.yaw, 2.0 * z0, 2.0 * z0, noise, give)
        if ctrl is not None:
            path = controller_lib.touch_path(ctrl, action, p, 2.0 * z0, noise.depth)
            p = p._replace(start=path.start)
            force_limit = limits[jnp.minimum(inst.food, limits.shape[0] - 1)]
        m = instance_model(scn, params.backgrounds, inst, p)
        if on_warp:  # see backend.py for what MJX-Warp needs done differently
            d = backend.place_static_geoms(m, scn.data0, statics)
        else:
            d = _mjx(mjx.make_data, m)
        zero_yaw = 0.0 * inst.yaw
        yaw_q = jnp.stack(
            [jnp.cos(inst.yaw / 2), zero_yaw, zero_yaw, jnp.sin(inst.yaw / 2)]
        )
        food0 = jnp.concatenate([inst.xy, z0[None]])
        qpos = d.qpos.at[fq : fq + 3].set(food0).at[fq + 3 : fq + 7].set(yaw_q)
        if arm_mode:
            q0 = arm.inverse_kinematics(p.start, p.rot)
            qpos = qpos.at[:6].set(q0)
            d = d.replace(qpos=qpos, ctrl=jnp.concatenate([q0, jnp.zeros(6)]))
        else:
            q0 = jnp.zeros(6)
            kq = scn.fork_qadr
            qpos = qpos.at[kq : kq + 3].set(p.start).at[kq + 3 : kq + 7].set(p.quat)
            d = d.replace(
                qpos=qpos,
                mocap_pos=d.mocap_pos.at[scn.mocap].set(p.start),
                mocap_quat=d.mocap_quat.at[scn.mocap].set(p.quat),
            )
        # Before the first step only the kinematics (xpos, xmat) are read: the
        # tines start above the item, so no tendon limit depends on a force, and
        # at rest ten_velocity is exactly 0. A full mjx.forward here would be a
        # second copy of collision and solver in the program, more than doubling
        # the time to trace it and nearly doubling the time to compile it.
        d = _mjx(mjx.kinematics, m, d)
        insert_end = p.insert_time + actions.PAUSE  # position control
        cut_dir = actions.path_shares(p) if along_path else jnp.array([1.0, 0.0])

        def step(c: _Carry, dt):
            d = c.data
            lengths, tip_in = _embedded(scn, inst, d)
            vel = d.ten_velocity[ten]
            if on_warp:
                force = backend.tendon_friction_forces(d, ten)
            else:  # MJX-JAX: fixed rows, in tendon order
                force = d.efc_force[row : row + 6]
            # 0 at rest (no cutting resistance while merely holding), 1 once the
            # tines advance faster than 2 * ADVANCE_SPEED
            advancing = jnp.clip(-vel[0] / ADVANCE_SPEED - 1.0, 0.0, 1.0)
            damage = jnp.clip(c.lateral_slip / inst.tine.damage_len, 0.0, 1.0)
            lateral_load = jnp.sqrt(force[1] ** 2 + force[2] ** 2)
            caps = tines.limits(
                inst.tine, lengths, tip_in, advancing, lateral_load, damage, cut_dir
            )
            fields = {"tendon_frictionloss": m.tendon_frictionloss.at[ten].set(caps)}
            if schedule is not None:  # this sample's timestep (a traced scalar)
                fields["opt.timestep"] = dt
            m_t = m.tree_replace(fields)
            fork_pos, fork_rot = d.xpos[scn.fork_body], d.xmat[scn.fork_body]
            f_w, tq_w = sensor.wrench(
                d.site_xpos, branches, force, fork_pos, fork_rot, lengths, give
            )
            f_norm, tq_norm = jnp.linalg.norm(f_w), jnp.linalg.norm(tq_w)
            if ctrl is None:
                state = c.ctrl
                pos, _ = actions.target(p, c.t + dt)
                inserting = c.t < insert_end
            else:
                state, pos = controller_lib.step(
                    ctrl,
                    path,
                    c.ctrl,
                    c.t + dt,
                    dt,
                    f_norm,
                    tq_norm,
                    force_limit,
                    fork_pos,
                )
                inserting = ~c.ctrl.stopped | (c.t < c.ctrl.t_stop + ctrl.hold)
            q_ref = c.q_ref
            if arm_mode:
                dq = arm.ik_step(q_ref, pos, p.rot)
                q_ref = q_ref + dq
                d = d.replace(ctrl=jnp.concatenate([q_ref, dq / dt]))
            else:
                d = d.replace(mocap_pos=d.mocap_pos.at[scn.mocap].set(pos))
            held = d.qpos[fq : fq + 7]  # where a lost item stays
            d = _mjx(mjx.step, m_t, d)
            d = d.replace(
                qpos=jnp.where(c.lost, d.qpos.at[fq : fq + 7].set(held), d.qpos),
                qvel=jnp.where(c.lost, d.qvel.at[fv : fv + 6].set(0.0), d.qvel),
            )
            total = jnp.sum(lengths)
            lat_rate = jnp.where(total > 0.0, jnp.sqrt(vel[1] ** 2 + vel[2] ** 2), 0.0)
            food = d.qpos[fq : fq + 3]
            moved = jnp.linalg.norm(food[:2] - inst.xy)
            bad = jnp.any(jnp.isnan(d.qpos)) | jnp.any(jnp.isnan(d.qvel))
            gap = jnp.linalg.norm(food - d.xpos[scn.fork_body])
            new = _Carry(
                data=d,
                q_ref=q_ref,
                lateral_slip=c.lateral_slip + lat_rate * dt,
                peak_axial=jnp.maximum(c.peak_axial, jnp.abs(force[0])),
                depth=jnp.maximum(c.depth, jnp.max(lengths)),
                slip=jnp.where(inserting, jnp.maximum(c.slip, moved), c.slip),
                nan=c.nan | bad,
                lost=c.lost | (gap > LOST_DISTANCE),
                t=c.t + dt,
                ctrl=state,
                target=pos,
                peak_force=jnp.maximum(c.peak_force, f_norm),
                peak_torque=jnp.maximum(c.peak_torque, tq_norm),
            )
            return new, sensor.fork_frame(fork_rot, f_w, tq_w)

        def judged(c: _Carry) -> jax.Array:
            """Success if the attempt were judged now."""
            lengths, _ = _embedded(scn, inst, c.data)
            rise = c.data.qpos[fq + 2] - z0
            on_fork = ~c.lost & (jnp.sum(lengths) > 0.0)
            return ~c.nan & on_fork & (rise > lift_ok)

        def sample(c: _Carry, xs):
            if schedule is None:
                c, wrench = jax.lax.scan(lambda c, _: step(c, dt), c, None, inner)
                wrench = jnp.mean(wrench, axis=0)
            else:  # xs: this sample's timestep and step count
                c, wrench = _loop_steps(step, c, *xs)
            pose = (c.data.qpos, c.target, judged(c)) if with_trace else None
            return c, (wrench, pose)

        zero = jnp.zeros(())
        no = jnp.zeros((), bool)
        state0 = controller_lib.init_state(zero)
        carry = _Carry(
            d, q0, zero, zero, zero, zero, no, no, zero, state0, p.start, zero, zero
        )
        # batched over every vmapped input
        carry = backend.batched_like(carry, p.insert_time, on_warp)
        xs = None if schedule is None else tuple(map(jnp.asarray, schedule))
        carry, (haptic, poses) = jax.lax.scan(sample, carry, xs, length=NUM_HAPTIC)
        d = carry.data
        rise = d.qpos[fq + 2] - z0
        valid = ~carry.nan
        success = judged(carry)
        clean = lambda x: jnp.where(valid, x, 0.0)  # noqa: E731
        outcome = Outcome(
            success=success,
            valid=valid,
            peak_axial_force=clean(carry.peak_axial),
            embedded_depth=clean(carry.depth),
            insertion_slip=clean(carry.slip),
            haptic=jnp.where(valid, haptic, 0.0),
            final_height=clean(rise),
            lateral_slip=clean(carry.lateral_slip),
            peak_force=clean(carry.peak_force),
            peak_torque=clean(carry.peak_torque),
            tripped=valid & carry.ctrl.tripped,
        )
        if not with_trace:
            return outcome
        trace = Trace(
            poses[0], poses[1], m.geom_size, m.geom_pos, m.geom_quat, poses[2]
        )
        return outcome, trace

    return attempt


def trace_actions(
    scn: scene_lib.Scene,
    params: SimParams,
    instance: Instances,
    key: jax.Array,
    food_names: tuple[str, ...] | None = None,
) -> tuple[Outcome, Trace]:
    """All six actions on one instance with the same noise key, with poses.

    food_names: as for make_attempt (per-food force thresholds need them).

    Returns:
      Outcome and Trace with a leading axis of 6 (numpy).
    """
    attempt = make_attempt(scn, params, with_trace=True, food_names=food_names)
    run = jax.jit(jax.vmap(attempt, in_axes=(None, None, 0)))
    return jax.device_get(run(key, instance, jnp.arange(actions.NUM_ACTIONS)))
