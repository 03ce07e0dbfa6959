"""Featurizer config: crops, SPANet-style networks, widths, unseen foods.

Variants: default (every banana unseen, as in the robot experiment) and
`configs/featurizer.py:paper` (banana, apple and grape unseen, as in the paper's
simulation study). The nested `sim` config is configs/sim.py (loaded by path
relative to this file), so `--config.sim.num_instances=...` sets the table.

Why these defaults (measurements): docs/featurizer.md.
"""

import importlib.util
import pathlib

from ml_collections import config_dict

_UNSEEN = {
    None: ("banana", "banana_unripe", "banana_ripe"),
    "robot": ("banana", "banana_unripe", "banana_ripe"),
    "paper": ("banana", "apple", "grape"),
}


def _sim_config() -> config_dict.ConfigDict:
    path = pathlib.Path(__file__).with_name("sim.py")
    spec = importlib.util.spec_from_file_location("mjx_bite_configs_sim", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.get_config()


def _train_defaults() -> config_dict.ConfigDict:
    from mjx_bite.perception.train import TrainConfig

    return config_dict.ConfigDict(TrainConfig()._asdict())


def get_config(variant: str | None = None) -> config_dict.ConfigDict:
    """Featurizer settings; `variant` picks the unseen-food list."""
    if variant not in _UNSEEN:
        raise ValueError(
            f"unknown variant {variant!r}; expected one of {list(_UNSEEN)}"
        )
    cfg = config_dict.ConfigDict()
    cfg.dims = (32, 64, 128, 256, 512, 1024, 2048)
    cfg.unseen = _UNSEEN[variant]
    cfg.test_fraction = 0.25  # held-out share of each seen food's instances
    cfg.seed = 0
    cfg.render_chunk = 256  # instances per compiled render / apply call
    cfg.alternatives = True  # PCA and random projection of the widest network
    cfg.views = 4  # rendered views per instance (1: one context per instance)
    cfg.examples_per_food = 2  # crops per food in example_crops.png
    cfg.render = config_dict.ConfigDict(
        dict(
            resolution=32,
            crop_half_width=0.045,
            camera_height=0.30,
            centre_jitter=0.004,
            light_jitter=0.35,
            brightness_sd=0.08,
            pixel_noise=0.02,
            depth_noise=0.001,
        )
    )
    cfg.train = _train_defaults()  # TrainConfig's fields: optimiser, losses, nets
    cfg.sim = _sim_config()
    return cfg
