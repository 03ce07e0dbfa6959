"""Scene: loads in both modes; every food x background rests on its support."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_bite import sim
from mjx_bite.sim import actions, instance, scene

from .conftest import instances_for


@pytest.mark.parametrize("mode", sim.FORK_MODES)
def test_scene_compiles(mode):
    scn = sim.make_scene(sim.SceneSpec(mode=mode))
    assert scn.mj_model.nv == 12
    assert scn.mj_model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert scn.mj_model.ntendon == 6


def test_bad_scene_spec_raises():
    with pytest.raises(ValueError, match="fork mode"):
        scene.build_xml(sim.SceneSpec(mode="gantry"))


def test_every_food_and_background_loads(fork_scene, sim_params, table):
    names = list(table.names)
    f = np.repeat(np.arange(len(names)), 3)
    b = np.tile(np.arange(3), len(names))
    inst = instances_for(table, [names[i] for i in f], b)
    noise = actions.ExecNoise(jnp.zeros(2), jnp.zeros(()), jnp.zeros(()), jnp.zeros(()))

    def one(i):
        x = sim.take(inst, i)
        z0 = x.half_size[2]
        p = actions.plan(jnp.int32(4), x.xy, x.yaw, 2 * z0, 2 * z0, noise)
        m = instance.instance_model(fork_scene, sim_params.backgrounds, x, p)
        with jax.numpy_rank_promotion("allow"), jax.numpy_dtype_promotion("standard"):
            d = mjx.make_data(m)
            yaw = jnp.stack(
                [jnp.cos(x.yaw / 2), 0 * x.yaw, 0 * x.yaw, jnp.sin(x.yaw / 2)]
            )
            fq = fork_scene.food_qadr
            q = d.qpos.at[fq : fq + 7].set(jnp.concatenate([x.xy, z0[None], yaw]))
            d = mjx.forward(m, d.replace(qpos=q))
        con = d.contact if hasattr(d, "contact") else d._impl.contact
        on_wall = jnp.any(con.geom == fork_scene.wall_geom, axis=1)
        wall = jnp.min(jnp.where(on_wall, con.dist, jnp.inf))
        floor = jnp.min(jnp.where(on_wall, jnp.inf, jnp.abs(con.dist)))
        wall_geom = (
            m.geom_pos[fork_scene.wall_geom],
            m.geom_quat[fork_scene.wall_geom],
        )
        return (
            m.body_mass[fork_scene.food_body],
            jnp.stack([floor, wall]),
            d.qacc,
            wall_geom,
        )

    mass, dist, qacc, (wall_pos, wall_quat) = jax.jit(jax.vmap(one))(jnp.arange(f.size))
    mass, dist = np.asarray(mass), np.asarray(dist)
    assert np.all(np.isfinite(np.asarray(qacc)))
    assert np.all((mass > 5e-4) & (mass < 0.1)), mass  # bite-sized: 0.5 g .. 100 g
    # the item rests on its support (within 0.5 mm) ...
    assert np.all(dist[:, 0] < 5e-4), dist[:, 0]
    # ... and on the wall background only, the rim stands beside it within the
    # sampled gap (support distance of the primitive, computed independently)
    half, yaw, xy = (np.asarray(v) for v in (inst.half_size, inst.yaw, inst.xy))
    shape = np.asarray(inst.shape)
    for i in range(f.size):
        w, x, y, z = np.asarray(wall_quat[i])
        normal = np.array(
            [2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)]
        )
        c, s_ = np.cos(yaw[i]), np.sin(yaw[i])
        n_local = np.array([[c, s_, 0], [-s_, c, 0], [0, 0, 1]]) @ -normal
        h = half[i]
        reach = {
            0: np.linalg.norm(h * n_local),
            1: np.abs(h) @ np.abs(n_local),
            2: (h[0] - h[1]) * abs(n_local[0]) + h[1],
        }[int(shape[i])]
        centre = np.array([xy[i, 0], xy[i, 1], h[2]])
        gap = (centre - np.asarray(wall_pos[i])) @ normal - reach
        if b[i] == 1:
            assert 0.0 < gap < 0.0045, (names[f[i]], gap)
        else:
            assert gap > 1.0
