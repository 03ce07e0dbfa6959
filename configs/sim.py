"""Simulation config: scene, instance/seed counts, chunking (`mjx-bite simulate`).

CPU default: 8 instances x 1 noise seed per food and background (all 19 foods x
3 backgrounds x 6 actions = 2736 attempts, 3-4 minutes from a cold compile cache
on 2 cores with split_shapes; fewer instances leave the featurizer too little to
learn from: at 2 per cell its food probe falls to 0.2-0.5). Fidelity scale (GPU):
--config.num_instances=64 --config.num_seeds=4 --config.chunk_size=8192.

Variant `configs/sim.py:until_touch`: the robot's until-touch controller with the
library refitted under it (configs/foods.py, get_config("until_touch")).
"""

import importlib.util
import pathlib

from ml_collections import config_dict


def _foods():
    path = pathlib.Path(__file__).with_name("foods.py")
    spec = importlib.util.spec_from_file_location("mjx_bite_configs_foods", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _background_physics() -> config_dict.ConfigDict:
    from mjx_bite.sim.scene import DEFAULT_BACKGROUNDS

    return config_dict.ConfigDict(
        {name: bg._asdict() for name, bg in DEFAULT_BACKGROUNDS.items()}
    )


def _until_touch() -> config_dict.ConfigDict:
    # defaults: the January 2019 data collection (25 N, 2 Nm; VS/TV 2 pushes of
    # 2.5 cm, TA 1 of 1.8 cm; lift 3 x 1 cm); food_force: name -> N overrides
    from mjx_bite.sim.controller import Controller

    fields = Controller()._asdict()
    fields["food_force"] = {}
    return config_dict.ConfigDict(fields)


# a variant is a library refit and the controller it was fitted under
VARIANTS = tuple(_foods().FITS)


def get_config(variant: str | None = None) -> config_dict.ConfigDict:
    """Default simulation settings; variant "until_touch" (module docstring)."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; expected one of {VARIANTS}")
    cfg = config_dict.ConfigDict()
    cfg.mode = "fork"  # "fork" (welded fork, fast) or "arm" (revolute arm + IK)
    # MJX implementation that steps the physics: "jax" (default; any device,
    # the CPU path) or "warp" (NVIDIA Warp, needs pip install -e ".[warp]";
    # see mjx_bite/sim/backend.py)
    cfg.backend = "jax"
    cfg.dt = 0.002
    cfg.iterations = 10
    cfg.ls_iterations = 16
    # where the tips' cutting resistance acts: "axial" (along the tines, the
    # model the library is calibrated for) or "path" (against the insertion
    # path, a model variant; see mjx_bite/sim/tines.py)
    cfg.tip_resistance = "axial"
    # how the fork is driven (mjx_bite/sim/controller.py): "position" (the
    # scripted insertion to 0.75 of the item's height, the model the library
    # is calibrated for), "until_touch" (the robot's controller: along the
    # path until the wrist force or torque norm trips, with the fields of
    # until_touch) or "iros2020" (until_touch with the IROS 2020 per-food
    # forces, 7-22 N, and 2 Nm)
    cfg.controller = "position" if variant is None else "until_touch"
    cfg.until_touch = _until_touch()
    cfg.num_instances = 8  # per food and background
    cfg.num_seeds = 1  # execution-noise seeds per instance and action
    cfg.seed = 0
    # fixed batch per call (CPU 64-256; GPU 8192+). On a CPU a call never runs
    # more than outcomes.CPU_MAX_ROLLOUTS (256) per device: XLA's CPU runtime
    # stalls with this model at 512+, so a larger value runs as several calls.
    cfg.chunk_size = 128
    # one single-shape-class program per class: three compiles, but each step
    # skips the other classes' geoms (2.2x faster on the 2-core CPU at 8 instances)
    cfg.split_shapes = True
    cfg.foods = tuple(_foods().FOODS)  # which foods to simulate
    cfg.backgrounds = ("isolated", "wall", "lettuce")
    cfg.library = _foods().get_config(variant)  # physical parameters per food
    # contact physics of each background (mjx_bite/sim/scene.py, Background):
    # contact solref (time constant s, damping ratio) and solimp, a factor on
    # the item's plate friction, a rim beside the item, and how far (m) the
    # tips may pierce into the support; e.g.
    # --config.background_physics.lettuce.friction_scale=1.0
    cfg.background_physics = _background_physics()
    return cfg
