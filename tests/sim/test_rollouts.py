"""Physics through the shared compiled fork-mode rollout (BATCH rows per call)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import sim
from mjx_bite.sim import skewer

from .conftest import BATCH, instances_for

LADDER = np.array([0.05, 0.1, 0.2, 0.35, 0.5, 0.8, 1.5, 4.0], np.float32)


@pytest.fixture(scope="module")
def random_batch(fork_runner, table):
    """BATCH random items (every shape class and background), random actions."""
    names = list(table.names)
    rng = np.random.default_rng(0)
    f = rng.integers(0, len(names), BATCH)
    f[:3] = [names.index(n) for n in ("carrot", "apple", "grape")]  # all shapes
    b = np.arange(BATCH) % 3
    inst = instances_for(table, [names[i] for i in f], b, seed=1)
    act = jnp.asarray(np.arange(BATCH) % 6, jnp.int32)
    keys = jax.random.split(jax.random.key(2), BATCH)
    out, trace = fork_runner(keys, inst, act)
    return inst, act, jax.device_get(out), jax.device_get(trace)


@pytest.fixture(scope="module")
def ladders(fork_runner, table):
    """One item at VS0 with a holding-strength ladder, then a density ladder."""
    base = sim.take(instances_for(table, ["banana_unripe"], [0], seed=4), 0)
    n = len(LADDER)

    def repeat(x):
        return jax.tree.map(lambda v: jnp.repeat(jnp.asarray(v)[None], n, axis=0), x)

    soft = repeat(base)
    soft = soft._replace(
        tine=soft.tine._replace(shaft_shear=soft.tine.shaft_shear * jnp.asarray(LADDER))
    )
    heavy = repeat(base)
    heavy = heavy._replace(density=heavy.density * jnp.asarray(LADDER[::-1] * 4.0))
    batch = jax.tree.map(lambda a, c: jnp.concatenate([a, c]), soft, heavy)
    key = jax.random.key(5)
    keys = jnp.stack([key] * BATCH)
    out, _ = fork_runner(keys, batch, jnp.zeros(BATCH, jnp.int32))
    return jax.device_get(out)


def test_tiny_batch_shapes_and_no_nan(random_batch):
    _, _, out, _ = random_batch
    assert out.success.shape == (BATCH,) and out.haptic.shape == (BATCH, 64, 6)
    assert np.all(out.valid), "NaN in a randomized rollout"
    for field in out:
        assert np.all(np.isfinite(np.asarray(field, np.float64)))
    assert np.any(out.embedded_depth > 0.0)
    # success only when the item went up with the fork
    assert np.all(out.final_height[out.success] > skewer.SUCCESS_LIFT)


def test_fork_reaches_waypoints(random_batch, fork_scene):
    _, _, _, trace = random_batch
    kq = fork_scene.fork_qadr
    err = np.linalg.norm(trace.qpos[:, :, kq : kq + 3] - trace.target, axis=-1)
    assert err.max() < 0.004, err.max()  # within 4 mm at every sample


def test_softer_never_succeeds_more_at_vs(ladders):
    s = ladders.success[: len(LADDER)]  # increasing holding strength
    assert np.all(ladders.valid)
    assert np.all(np.diff(s.astype(int)) >= 0), s
    assert s[-1] and not s[0], s  # the ladder spans the transition


def test_heavier_never_succeeds_more_at_vs(ladders):
    s = ladders.success[len(LADDER) :]  # decreasing density
    assert np.all(np.diff(s.astype(int)) >= 0), s


def test_ejected_item_stops_the_rollout_instead_of_nan(fork_runner, table, fork_scene):
    """A thin, very hard carrot against the wall at roll 0 is squeezed out sideways.

    Without the LOST_DISTANCE freeze some of these rollouts fly the item into
    contacts the solver cannot resolve and end in NaN.
    """
    inst = instances_for(table, ["carrot"] * BATCH, [1] * BATCH, seed=11)
    # the rim (away from the plate's centre) on the side roll 0 pushes towards
    along = jnp.stack([jnp.cos(inst.yaw), jnp.sin(inst.yaw)], axis=-1)
    inst = inst._replace(
        xy=0.01 * along,
        tine=inst.tine._replace(pen_pressure=jnp.full((BATCH,), 2e7, jnp.float32)),
    )
    act = jnp.asarray(np.arange(BATCH) % 3 * 2, jnp.int32)  # VS0, TV0, TA0
    keys = jax.random.split(jax.random.key(12), BATCH)
    out, trace = jax.device_get(fork_runner(keys, inst, act))
    assert np.all(out.valid), "NaN after the item left the fork"
    fq, kq = fork_scene.food_qadr, fork_scene.fork_qadr
    gap = np.linalg.norm(
        trace.qpos[:, -1, fq : fq + 3] - trace.qpos[:, -1, kq : kq + 3], axis=-1
    )
    lost = gap > skewer.LOST_DISTANCE
    assert lost.any(), gap  # the case really ejects items
    assert not np.any(out.success[lost])
    # held still from the moment it was lost, while the fork goes on lifting
    for b in np.flatnonzero(lost):
        food = trace.qpos[b, -2:, fq : fq + 7]
        np.testing.assert_array_equal(food[0], food[1])
    err = np.linalg.norm(trace.qpos[:, :, kq : kq + 3] - trace.target, axis=-1)
    assert err.max() < 0.004, err.max()
