"""MJX skewering simulation: scene, food library, actions, tine model, rollouts."""

import contextlib
import io

# mujoco.mjx prints "Failed to import warp ..." (twice) on import when its
# optional warp backend is absent, which it is here: the JAX backend is used.
# Import it once with that output swallowed; later imports reuse the module.
with contextlib.redirect_stdout(io.StringIO()):
    import mujoco.mjx  # noqa: F401

from mjx_bite.sim.actions import ACTION_NAMES, NUM_ACTIONS
from mjx_bite.sim.controller import CONTROLLERS, Controller
from mjx_bite.sim.foods import FoodSpec, FoodTable, food_table, make_library
from mjx_bite.sim.randomize import (
    Instances,
    grid_indices,
    respread,
    sample_instances,
    take,
)
from mjx_bite.sim.scene import BACKGROUNDS, FORK_MODES, Scene, SceneSpec, make_scene
from mjx_bite.sim.skewer import Outcome, SimParams, make_attempt

__all__ = [
    "ACTION_NAMES",
    "BACKGROUNDS",
    "CONTROLLERS",
    "Controller",
    "FORK_MODES",
    "FoodSpec",
    "FoodTable",
    "Instances",
    "NUM_ACTIONS",
    "Outcome",
    "Scene",
    "SceneSpec",
    "SimParams",
    "food_table",
    "grid_indices",
    "make_attempt",
    "make_library",
    "make_scene",
    "respread",
    "sample_instances",
    "take",
]
