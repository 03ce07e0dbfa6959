"""Arm mode (revolute arm + differential IK): one tiny batch, waypoints, no NaN."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjx_bite import sim
from mjx_bite.sim import skewer

from .conftest import instances_for


@pytest.mark.slow
def test_arm_batch_tracks_waypoints(table, sim_params):
    scn = sim.make_scene(sim.SceneSpec(mode="arm"))
    attempt = skewer.make_attempt(scn, sim_params, with_trace=True)
    names = ["apple", "banana_ripe", "carrot", "grape", "kale", "celery"]
    inst = instances_for(table, names, [0, 1, 2, 0, 1, 2], seed=3)
    act = jnp.arange(6, dtype=jnp.int32)
    keys = jax.random.split(jax.random.key(0), 6)
    out, trace = jax.device_get(jax.jit(jax.vmap(attempt))(keys, inst, act))
    assert np.all(out.valid)
    m, d = scn.mj_model, mujoco.MjData(scn.mj_model)
    err = []
    for i in range(6):
        for k in range(trace.qpos.shape[1]):
            d.qpos[:] = trace.qpos[i, k]
            mujoco.mj_kinematics(m, d)
            err.append(np.linalg.norm(d.xpos[scn.fork_body] - trace.target[i, k]))
    assert max(err) < 0.005, max(err)  # the IK-driven arm follows within 5 mm
