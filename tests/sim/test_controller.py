"""The wrist sensor and the until-touch controller (shared compiled rollouts)."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjx_bite.sim import controller as controller_lib
from mjx_bite.sim import instance, sensor, skewer

from .conftest import BATCH, TEST_CONTROLLER, instances_for

HALF = BATCH // 2
G = 9.81


@pytest.fixture(scope="module")
def held_items(fork_runner, table):
    """Firm items made strong enough to hang on the fork, VS0, isolated (position)."""
    names = ["banana_unripe", "apple", "strawberry", "kiwi"] * (BATCH // 4)
    inst = instances_for(table, names, [0] * BATCH, seed=3)
    inst = inst._replace(
        tine=inst.tine._replace(shaft_shear=inst.tine.shaft_shear * 20.0)
    )
    keys = jax.random.split(jax.random.key(4), BATCH)
    out, trace = fork_runner(keys, inst, jnp.zeros(BATCH, jnp.int32))
    return inst, jax.device_get(out), jax.device_get(trace)


def test_sensor_reads_the_weight_of_a_held_item(held_items, fork_scene):
    """Static case: the item hangs at rest, so the forces on the fork (the tine
    tendons' branches) sum to its weight, acting through its centre."""
    inst, out, trace = held_items
    assert np.all(out.valid) and np.all(out.success), out.success
    fq, kq = fork_scene.food_qadr, fork_scene.fork_qadr
    mass = np.array(
        [
            instance.mass_inertia(s, h, r)[0]
            for s, h, r in zip(inst.shape, inst.half_size, inst.density)
        ]
    )
    for b in range(BATCH):
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, trace.qpos[b, -1, kq + 3 : kq + 7].astype(np.float64))
        rot = rot.reshape(3, 3)
        force = rot @ out.haptic[b, -1, :3]
        torque = rot @ out.haptic[b, -1, 3:]
        weight = np.array([0.0, 0.0, -mass[b] * G])
        np.testing.assert_allclose(force, weight, atol=0.03 * mass[b] * G)
        point = trace.qpos[b, -1, kq : kq + 3] - sensor.SENSOR_OFFSET * rot[:, 2]
        lever = trace.qpos[b, -1, fq : fq + 3] - point
        np.testing.assert_allclose(
            torque, np.cross(lever, weight), atol=0.03 * mass[b] * G * 0.1
        )


@pytest.fixture(scope="module")
def tripping(touch_runner, table):
    """Rows 0-7: carrot with very hard tips (trips); 8-15: ripe banana (soft)."""
    names = ["carrot"] * HALF + ["banana_ripe"] * HALF
    inst = instances_for(table, names, [0] * BATCH, seed=5)
    hard = jnp.where(jnp.arange(BATCH) < HALF, 3e7, inst.tine.pen_pressure)
    inst = inst._replace(tine=inst.tine._replace(pen_pressure=hard))
    keys = jax.random.split(jax.random.key(6), BATCH)
    out, trace = touch_runner(keys, inst, jnp.zeros(BATCH, jnp.int32))
    return inst, jax.device_get(out), jax.device_get(trace)


def test_a_stiff_item_trips_before_the_length_limit_and_a_soft_one_does_not(
    tripping,
):
    inst, out, trace = tripping
    assert np.all(out.valid)
    top = 2.0 * np.asarray(inst.half_size[:, 2])
    reach = top - trace.target[:, :, 2].min(axis=1)  # deepest target below the top
    limit = TEST_CONTROLLER.push_length
    stiff, soft = slice(0, HALF), slice(HALF, BATCH)
    assert np.all(out.tripped[stiff]) and not np.any(out.tripped[soft])
    # stopped at the threshold: the reading reached it, and it stopped short
    assert np.all(out.peak_force[stiff] >= TEST_CONTROLLER.force)
    assert np.all(out.peak_force[stiff] <= 1.5 * TEST_CONTROLLER.force)
    assert np.all(reach[stiff] < limit - 0.002), reach[stiff]
    # the soft item never reaches the threshold and is pushed the whole length
    assert np.all(out.peak_force[soft] < TEST_CONTROLLER.force)
    # (up to 3 sd of the depth noise)
    np.testing.assert_allclose(reach[soft], limit, atol=0.0045)


def test_until_touch_holds_then_lifts_without_nan(tripping):
    _, out, trace = tripping
    for field in out:
        assert np.all(np.isfinite(np.asarray(field, np.float64)))
    z = trace.target[:, :, 2]
    low = z.argmin(axis=1)
    # after the deepest point the target only rises (hold, then lift), by the lift
    for b in range(BATCH):
        assert np.all(np.diff(z[b, low[b] :]) >= -1e-7)
        np.testing.assert_allclose(
            z[b, -1] - z[b, low[b]], TEST_CONTROLLER.lift, atol=1e-3
        )


def test_controller_fields_are_validated_with_their_names():
    with pytest.raises(ValueError, match="speed"):
        controller_lib.make_controller("until_touch", {"speed": 0.0})
    with pytest.raises(ValueError, match="wait"):
        controller_lib.make_controller("until_touch", {"wait": float("nan")})
    with pytest.raises(ValueError, match="num_pushes"):
        controller_lib.make_controller("until_touch", {"num_pushes": 0})
    for stride in (0, 1.5):
        with pytest.raises(ValueError, match="wait_stride"):
            controller_lib.make_controller("until_touch", {"wait_stride": stride})
        # a Controller built by _replace is named too, not a ZeroDivisionError
        bad = controller_lib.make_controller("until_touch")._replace(wait_stride=stride)
        with pytest.raises(ValueError, match="wait_stride"):
            controller_lib.sample_schedule(bad, 0.002, 16, 64)
    with pytest.raises(ValueError, match="unknown fields"):
        controller_lib.make_controller("until_touch", {"forse": 3.0})
    with pytest.raises(ValueError, match="expected one of"):
        controller_lib.make_controller("pid")
    assert controller_lib.make_controller("position") is None
    iros = controller_lib.make_controller("iros2020")
    got = controller_lib.force_thresholds(iros, ("apple", "carrot", "banana_ripe"))
    np.testing.assert_array_equal(got, [7.0, 22.0, 15.0])


def test_the_sim_config_reaches_the_controller_through_specs():
    from mjx_bite import specs
    from tests.modules import REPO, load_module

    get_config = load_module(REPO / "configs/sim.py", "sim_config_ctrl").get_config
    assert specs.sim_spec(get_config()).params.controller is None  # the default
    cfg = get_config()
    cfg.controller = "until_touch"
    cfg.until_touch.speed = 0.02
    ctrl = specs.sim_spec(cfg).params.controller
    assert ctrl == controller_lib.Controller(speed=0.02)
    cfg.controller = "iros2020"
    assert dict(specs.sim_spec(cfg).params.controller.food_force)["carrot"] == 22.0
    cfg = get_config()
    cfg.controller = "until_touch"
    cfg.until_touch.food_force = {"durian": 9.0}
    with pytest.raises(ValueError, match="unknown foods"):
        specs.sim_spec(cfg)
    cfg.until_touch.food_force = {"apple": -1.0}
    with pytest.raises(ValueError, match="food_force"):
        specs.sim_spec(cfg)


def test_the_judging_wait_takes_coarser_steps_over_the_same_time():
    """Every haptic sample still spans inner * dt; the full-rate samples cover
    the slowest attempt's insertion, hold and lift, and only the wait's are
    coarser (wait_stride 2: half the steps, twice as long)."""
    ctrl, dt = controller_lib.Controller(), 0.002
    inner = skewer.steps_per_sample(dt, controller_lib.episode_time(ctrl))
    timestep, steps = controller_lib.sample_schedule(ctrl, dt, inner, 64)
    np.testing.assert_allclose(timestep * steps, inner * dt, rtol=1e-6)
    fine = int(np.sum(steps == inner))
    assert np.all(steps[:fine] == inner) and np.all(timestep[:fine] == np.float32(dt))
    active = controller_lib.active_time(ctrl)
    assert fine * inner * dt >= active > (fine - 1) * inner * dt
    np.testing.assert_array_equal(steps[fine:], inner // 2)
    assert steps.sum() < 0.7 * 64 * inner  # the wait is most of the episode
    one = ctrl._replace(wait_stride=1)
    assert controller_lib.sample_schedule(one, dt, inner, 64) is None
    # what a benchmark counts as the steps of an attempt, under each controller
    params = skewer.SimParams(backgrounds={})
    assert skewer.steps_per_attempt(dt, params) == 64 * skewer.steps_per_sample(dt)
    assert skewer.steps_per_attempt(dt, params._replace(controller=one)) == 64 * inner
    assert skewer.steps_per_attempt(dt, params._replace(controller=ctrl)) == steps.sum()


@pytest.mark.slow
def test_a_coarser_wait_keeps_the_outcomes(fork_scene, sim_params, table):
    """The same attempts with the wait at stride 1 and 2: the same successes."""
    names = ["apple", "banana_ripe", "kiwi", "strawberry"] * (BATCH // 4)
    inst = instances_for(table, names, [0, 1, 2, 0] * (BATCH // 4), seed=8)
    actions = jnp.arange(BATCH, dtype=jnp.int32) % 6
    keys = jax.random.split(jax.random.key(9), BATCH)
    success = []
    for stride in (1, 2):
        ctrl = TEST_CONTROLLER._replace(wait=1.0, wait_stride=stride)
        attempt = skewer.make_attempt(
            fork_scene, sim_params._replace(controller=ctrl), food_names=table.names
        )
        out = jax.device_get(jax.jit(jax.vmap(attempt))(keys, inst, actions))
        assert np.all(out.valid)
        success.append(out.success)
    assert 0 < success[0].sum() < BATCH  # both outcomes occur
    np.testing.assert_array_equal(success[0], success[1])
