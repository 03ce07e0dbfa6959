"""Physics backend setting: validation (no Warp needed) and Warp against JAX."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from configs import sim as sim_config
from mjx_bite import outcomes, sim, specs
from mjx_bite.io import content_hash
from mjx_bite.sim import backend, skewer

from .conftest import instances_for

needs_warp = pytest.mark.skipif(
    backend.warp_status() is not None,
    reason=f"warp backend unavailable: {backend.warp_status()}",
)


def test_default_backend_is_jax():
    assert sim_config.get_config().backend == "jax"
    assert specs.sim_spec(sim_config.get_config()).table.scene.backend == "jax"


def test_unknown_backend_is_named_before_compute():
    cfg = sim_config.get_config()
    cfg.backend = "bullet"
    with pytest.raises(ValueError, match=r"backend 'bullet'.*\('jax', 'warp'\)"):
        specs.sim_spec(cfg)
    with pytest.raises(ValueError, match="backend 'bullet'"):
        sim.make_scene(sim.SceneSpec(backend="bullet"))


def test_missing_warp_says_how_to_install(monkeypatch):
    monkeypatch.setattr(
        backend,
        "warp_status",
        lambda: "warp is not importable (No module named 'warp')",
    )
    cfg = sim_config.get_config()
    cfg.backend = "warp"
    with pytest.raises(
        ValueError, match=r"not importable.*pip install -e \"\.\[warp\]\""
    ):
        specs.sim_spec(cfg)


def test_jax_cache_key_ignores_the_backend_field():
    """JAX tables keep the keys they had before the field; Warp gets its own."""
    spec = outcomes.TableSpec(scene=sim.SceneSpec(), foods=("apple",))
    keyed = outcomes._keyed_spec(spec)
    assert keyed.scene == tuple(spec.scene)[:-1]  # backend is the last field
    warp = spec._replace(scene=spec.scene._replace(backend="warp"))
    assert content_hash(outcomes._keyed_spec(warp)) != content_hash(keyed)


def test_live_env_refuses_warp(tmp_path):
    from mjx_bite.envs.live import LiveSpec, make

    cfg = sim_config.get_config()
    sim_spec = specs.sim_spec(cfg)
    scene = sim_spec.table.scene._replace(backend="warp")
    sim_spec = sim_spec._replace(table=sim_spec.table._replace(scene=scene))
    with pytest.raises(ValueError, match="JAX physics backend only"):
        make(LiveSpec(sim=sim_spec), 8, cache_dir=tmp_path)


@needs_warp
def test_warp_matches_jax_on_a_tiny_batch(table, sim_params):
    """Two ellipsoid attempts (plate, and rim: a per-rollout world geom) agree."""
    inst = instances_for(table, ["banana_ripe", "strawberry"], [0, 1])
    acts = jnp.array([4, 0], jnp.int32)
    keys = jax.random.split(jax.random.key(3), 2)
    out = {}
    for name in backend.BACKENDS:
        scn = sim.make_scene(sim.SceneSpec(shapes=(0,), backend=name), max_worlds=2)
        attempt = skewer.make_attempt(scn, sim_params)
        out[name] = jax.device_get(jax.jit(jax.vmap(attempt))(keys, inst, acts))
    ref, got = out["jax"], out["warp"]
    assert got.valid.all()
    np.testing.assert_array_equal(got.success, ref.success)
    np.testing.assert_allclose(got.embedded_depth, ref.embedded_depth, atol=5e-4)
    np.testing.assert_allclose(got.final_height, ref.final_height, atol=2e-3)


@needs_warp
def test_warp_rim_pose_comes_from_the_model():
    """MJX-Warp never moves world geoms itself: place_static_geoms must."""
    scn = sim.make_scene(sim.SceneSpec(shapes=(0,), backend="warp"), max_worlds=1)
    w = scn.wall_geom
    m = scn.model.tree_replace(
        {
            "geom_pos": scn.model.geom_pos.at[w].set(jnp.array([0.1, 0.0, 0.03])),
            "geom_quat": scn.model.geom_quat.at[w].set(
                jnp.array([np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0])
            ),
        }
    )
    d = backend.place_static_geoms(m, scn.data0, (scn.floor_geom, w))
    np.testing.assert_allclose(d.geom_xpos[w], [0.1, 0.0, 0.03], atol=1e-7)
    # the plane's normal (its local z) now points along +x
    np.testing.assert_allclose(d.geom_xmat[w][:, 2], [1.0, 0.0, 0.0], atol=1e-6)
