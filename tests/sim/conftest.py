"""Shared compiled rollouts for the sim tests (one program per fork mode and shape)."""

import jax
import numpy as np
import pytest

from configs import foods as foods_config
from mjx_bite import sim
from mjx_bite.sim import controller as controller_lib
from mjx_bite.sim import scene as scene_lib
from mjx_bite.sim import skewer

BATCH = 16  # the one batch shape of the fast physics tests


@pytest.fixture(scope="session")
def library():
    return sim.make_library(foods_config.FOODS)


@pytest.fixture(scope="session")
def table(library):
    return sim.food_table(library)


@pytest.fixture(scope="session")
def sim_params():
    return skewer.SimParams(backgrounds=scene_lib.background_arrays())


@pytest.fixture(scope="session")
def fork_scene():
    return sim.make_scene(sim.SceneSpec(mode="fork"))


@pytest.fixture(scope="session")
def fork_runner(fork_scene, sim_params):
    """jit(vmap) of the traced fork-mode attempt; always called with BATCH rows."""
    attempt = skewer.make_attempt(fork_scene, sim_params, with_trace=True)
    run = jax.jit(jax.vmap(attempt))

    def call(keys, instances, actions):
        n = int(np.shape(actions)[0])
        if n != BATCH:
            raise ValueError(f"tests must call the shared runner with {BATCH} rows")
        return run(keys, instances, actions)

    return call


def instances_for(table, names, backgrounds, seed=0):
    """Instances of the named foods on the given background indices."""
    idx = np.array([table.names.index(n) for n in names], np.int32)
    return sim.sample_instances(
        jax.random.key(seed), table, idx, np.asarray(backgrounds, np.int32)
    )


# a short until-touch controller for the fast tests: one 6 mm push (a soft item
# reaches the length limit above the plate), an IROS-like 8 N, no judging wait
TEST_CONTROLLER = controller_lib.Controller(
    force=8.0, num_pushes=1, push_length=0.006, lift_time=0.3, wait=0.0
)


@pytest.fixture(scope="session")
def touch_runner(fork_scene, sim_params, table):
    """jit(vmap) of the traced attempt under TEST_CONTROLLER; BATCH rows per call."""
    params = sim_params._replace(controller=TEST_CONTROLLER)
    attempt = skewer.make_attempt(
        fork_scene, params, with_trace=True, food_names=table.names
    )
    run = jax.jit(jax.vmap(attempt))

    def call(keys, instances, actions):
        if int(np.shape(actions)[0]) != BATCH:
            raise ValueError(f"tests must call the shared runner with {BATCH} rows")
        return run(keys, instances, actions)

    return call
