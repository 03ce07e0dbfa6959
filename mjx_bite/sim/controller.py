"""The robot's skewering controller: move along the path until touch, then lift.

Two controllers drive the fork (a structural choice, one compiled program each):

* ``"position"`` (``SimParams.controller is None``): the scripted trajectory of
  ``actions.target``, inserting to a set depth (0.75 of the item's height).
* the until-touch controller of the robot (``Controller``): the fork moves
  along the action's path at ``speed`` until the wrist sensor's force norm
  reaches ``force`` or its torque norm ``torque`` (a trip) or the path's
  length limit ends the push; it holds where it is for ``hold`` seconds, lifts
  by ``lift`` over ``lift_time`` with a smooth profile, and waits ``wait``
  seconds before success is judged (at the end of the episode).

The length limit is measured from the item's top along the path: VS and TV
push up to ``num_pushes * push_length`` (2 x 2.5 cm in the January 2019
data collection), TA ``num_pushes_ta * push_length_ta`` (1 x 1.8 cm). The
pushes are one continuous motion here: the robot's second push only started
when the first had not tripped. A trip is per-rollout state of the scan, not
Python control flow.

References:
  personalrobotics/ada_demos `feeding/` (January 2019 data collection, commit
  b65c53b; IROS 2020 experiment, branch demo/online, commit 69b5474) and
  rewd_controllers `MoveUntilTouchTopicController` (norms of the 3-D force and
  torque against their thresholds).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.sim import actions

CONTROLLERS = ("position", "until_touch", "iros2020")

# IROS 2020 (demo/online, config/feeding_demo.yaml) per-food force thresholds
# (N), torque 2 Nm; the bananas of the paper's experiment use banana's.
IROS2020_FORCE = {
    "apple": 7.0,
    "banana": 15.0,
    "bell_pepper": 7.0,
    "broccoli": 7.0,
    "cantaloupe": 15.0,
    "carrot": 22.0,
    "cauliflower": 7.0,
    "celery": 22.0,
    "cherry_tomato": 7.0,
    "grape": 7.0,
    "honeydew": 7.0,
    "kiwi": 7.0,
    "strawberry": 7.0,
    "lettuce": 7.0,
    "spinach": 7.0,
    "kale": 7.0,
    "banana_ripe": 15.0,
    "banana_unripe": 15.0,
}
IROS2020_TORQUE = 2.0  # Nm


class Controller(NamedTuple):
    """Settings of the until-touch controller (Python floats; closed over)."""

    force: float = 25.0  # N, force-norm threshold (2019 data collection)
    torque: float = 2.0  # Nm, torque-norm threshold about the sensor point
    # food name -> force threshold (N) where it differs from `force`
    food_force: tuple[tuple[str, float], ...] = ()
    push_length: float = 0.025  # m per push, VS and TV
    num_pushes: int = 2
    push_length_ta: float = 0.018  # m per push, TA
    num_pushes_ta: int = 1
    speed: float = 0.05  # m/s along the path
    hold: float = 0.1  # s held where the insertion stopped, before the lift
    lift: float = 0.03  # m (3 x 1 cm in 2019)
    lift_time: float = 0.6  # s
    # s after the lift before success is judged (the robot: about 4 s). Items
    # still slip off late: at 4 s, 5.5% of 128 random attempts had another
    # outcome than right after the lift, 1.6% than at 3.0 s, none than at
    # 3.35 s (docs/until_touch.md), so 3.4 s keeps the outcomes of 4 s
    wait: float = 3.4
    # the wait's physics steps are this many timesteps long (the fork holds
    # still there): at 2, 10 of 640 random attempts had another outcome than
    # with full-rate steps, at 3 about 5%, at 4 20-30% (docs/until_touch.md)
    wait_stride: int = 2


def make_controller(
    name: str, fields: Mapping | None = None, foods: Sequence[str] | None = None
) -> Controller | None:
    """Validated controller of a config: None for "position".

    Args:
      name: one of CONTROLLERS. "iros2020" is the until-touch controller with
        the IROS 2020 per-food forces and torque (its other fields from
        `fields`).
      fields: Controller fields (e.g. `config.until_touch` as a dict); missing
        ones keep their defaults, unknown ones are an error.
      foods: the table's foods; when given, per-food forces of `fields` must
        name foods among them.

    Returns:
      None (position control) or a Controller.
    """
    if name not in CONTROLLERS:
        raise ValueError(f"controller {name!r}: expected one of {CONTROLLERS}")
    fields = dict(fields or {})
    unknown = sorted(set(fields) - set(Controller._fields))
    if unknown:
        raise ValueError(
            f"until_touch: unknown fields {unknown}; expected {Controller._fields}"
        )
    if name == "position":
        return None
    food_force = fields.pop("food_force", ())
    if isinstance(food_force, Mapping):
        food_force = tuple(sorted(food_force.items()))
    ctrl = Controller(**fields, food_force=tuple(food_force))
    if foods is not None:
        unknown = sorted({f for f, _ in ctrl.food_force} - set(foods))
        if unknown:
            raise ValueError(f"until_touch.food_force names unknown foods {unknown}")
    if name == "iros2020":
        ctrl = ctrl._replace(
            torque=IROS2020_TORQUE, food_force=tuple(sorted(IROS2020_FORCE.items()))
        )
    return check_controller(ctrl)


def check_controller(ctrl: Controller) -> Controller:
    """ctrl, or a ValueError naming every bad field."""
    problems = []
    positive = ("force", "torque", "push_length", "push_length_ta", "speed")
    for k in positive + ("lift", "lift_time"):
        v = getattr(ctrl, k)
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0.0):
            problems.append(f"{k}={v!r} must be a finite number > 0")
    for k in ("hold", "wait"):
        v = getattr(ctrl, k)
        if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0.0):
            problems.append(f"{k}={v!r} must be a finite number >= 0")
    for k in ("num_pushes", "num_pushes_ta", "wait_stride"):
        v = getattr(ctrl, k)
        if not (isinstance(v, int) and v >= 1):
            problems.append(f"{k}={v!r} must be an integer >= 1")
    for food, f in ctrl.food_force:
        if not (isinstance(f, int | float) and math.isfinite(f) and f > 0.0):
            problems.append(f"food_force[{food!r}]={f!r} must be a finite number > 0")
    if problems:
        raise ValueError("until_touch controller: " + "; ".join(problems))
    return ctrl


def force_thresholds(ctrl: Controller, food_names: Sequence[str]) -> np.ndarray:
    """Force threshold per food index [F] (N), for the table's food names."""
    per_food = dict(ctrl.food_force)
    return np.array([per_food.get(n, ctrl.force) for n in food_names], np.float32)


def max_insert_time(ctrl: Controller) -> float:
    """Longest insertion (s): clearance plus every push of VS/TV, at speed."""
    clear = actions.CLEARANCE / math.cos(actions.TILT)  # TA's slant clearance
    longest = max(
        ctrl.num_pushes * ctrl.push_length, ctrl.num_pushes_ta * ctrl.push_length_ta
    )
    return (clear + longest) / ctrl.speed


def episode_time(ctrl: Controller) -> float:
    """Episode length (s) that fits the slowest attempt and the judging wait."""
    return active_time(ctrl) + ctrl.wait


def active_time(ctrl: Controller) -> float:
    """Time (s) by which every attempt has ended its lift: the wait starts after."""
    return max_insert_time(ctrl) + ctrl.hold + ctrl.lift_time


def sample_schedule(
    ctrl: Controller, dt: float, inner: int, num_samples: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """Timestep and physics steps of each haptic sample, or None for all alike.

    The samples that end by `active_time` run `inner` steps of `dt`; the
    later ones, the judging wait, run about inner / wait_stride steps of
    inner * dt / that count, so every sample still spans inner * dt.

    Returns:
      (timestep [num_samples] float32 s, steps [num_samples] int32), or None
      when wait_stride is 1 (every sample `inner` steps of `dt`).

    Raises:
      ValueError naming a bad field (check_controller), e.g. a Controller built
      by _replace with wait_stride 0.
    """
    check_controller(ctrl)
    if ctrl.wait_stride == 1:
        return None
    fine = min(num_samples, math.ceil(active_time(ctrl) / (inner * dt) - 1e-9))
    coarse = max(1, round(inner / ctrl.wait_stride))
    wait = num_samples - fine
    timestep = np.array([dt] * fine + [inner * dt / coarse] * wait, np.float32)
    return timestep, np.array([inner] * fine + [coarse] * wait, np.int32)


class Path(NamedTuple):
    """The until-touch path of one attempt (world frame)."""

    start: jax.Array  # [3] tips' centre at t = 0
    direction: jax.Array  # [3] unit vector of the motion
    length: jax.Array  # [] m, the length limit (clearance + pushes)


def touch_path(
    ctrl: Controller,
    action: jax.Array,
    p: actions.Plan,
    top: jax.Array,
    depth_noise: jax.Array,
) -> Path:
    """Path of the until-touch controller for an action's Plan.

    The direction, the aim point on the plate and the tilt are the Plan's
    (execution noise included); the path starts CLEARANCE above the item's top
    and its length limit runs the pushes from the top along the path (the
    depth noise lengthens or shortens it).
    """
    pitch = action // 2
    direction = p.end - p.start
    direction = direction / jnp.linalg.norm(direction)
    down = jnp.maximum(-direction[2], 0.2)
    # the point of the path at the item's top level, over the aimed spot
    at_top = p.end - direction * (top - p.end[2]) / down
    clear = actions.CLEARANCE / down
    is_ta = pitch == 2
    pushes = jnp.where(
        is_ta,
        ctrl.num_pushes_ta * ctrl.push_length_ta,
        ctrl.num_pushes * ctrl.push_length,
    )
    return Path(
        start=at_top - direction * clear,
        direction=direction,
        length=clear + jnp.maximum(pushes + depth_noise, 0.001),
    )


class State(NamedTuple):
    """Per-rollout controller state in the scan carry (all [])."""

    s: jax.Array  # m travelled along the path
    stopped: jax.Array  # bool, the insertion has ended (trip or length limit)
    tripped: jax.Array  # bool, it ended on the force/torque threshold
    t_stop: jax.Array  # s, when it ended (0 until then)


def init_state(like: jax.Array) -> State:
    zero = jnp.zeros_like(like)
    return State(zero, zero > 1.0, zero > 1.0, zero)


def smooth(s: jax.Array) -> jax.Array:
    """Smoothstep 3 s^2 - 2 s^3 on [0, 1]."""
    s = jnp.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def step(
    ctrl: Controller,
    path: Path,
    state: State,
    t_next: jax.Array,
    dt: float,
    force_norm: jax.Array,
    torque_norm: jax.Array,
    force_limit: jax.Array,
    tips: jax.Array,
) -> tuple[State, jax.Array]:
    """One control step: the new state and the tips' target [3] at t_next.

    The sensor reading is that of the current data (the last physics step),
    as the robot's controller acts on its latest F/T sample. On a trip the
    target moves back to where the tips are (their place along the path): the
    arm holds where it is, not where its command had already got to, which
    would press on by the mount's tracking lag.

    Args:
      force_limit: [] N, this item's force threshold.
      tips: [3] the tips' centre now.
    """
    moving = ~state.stopped
    over = (force_norm >= force_limit) | (torque_norm >= ctrl.torque)
    trip = moving & over
    s_next = jnp.minimum(state.s + ctrl.speed * dt, path.length)
    advance = moving & ~trip
    here = jnp.clip(jnp.dot(tips - path.start, path.direction), 0.0, state.s)
    s = jnp.where(advance, s_next, jnp.where(trip, here, state.s))
    ends = trip | (advance & (s_next >= path.length))
    new = State(
        s=s,
        stopped=state.stopped | ends,
        tripped=state.tripped | trip,
        t_stop=jnp.where(moving & ends, t_next, state.t_stop),
    )
    rise = jnp.where(
        new.stopped, smooth((t_next - new.t_stop - ctrl.hold) / ctrl.lift_time), 0.0
    )
    up = jnp.array([0.0, 0.0, ctrl.lift])
    return new, path.start + path.direction * s + up * rise
