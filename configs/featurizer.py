"""Featurizer config: crops, SPANet-style networks, widths, unseen foods.

Variants: default (every banana unseen, as in the robot experiment) and
`configs/featurizer.py:paper` (banana, apple and grape unseen, as in the paper's
simulation study). The nested `sim` config is configs/sim.py (loaded by path
relative to this file), so `--config.sim.num_instances=...` sets the table.

CPU defaults: 32 x 32 crops (64 x 64 works; training cost grows with pixels), a
small conv trunk (16, 32, 32 channels), 150 epochs of minibatch 32 at Adam step
4e-3 decayed to 0 (cosine) with the gradient's global norm clipped at 1, a
food-identity term of weight 2 (train.food_weight; 0 gives the plain SPANet
objective), and dropout 0.5 on the d features during training (train.dropout;
the contexts are always the whole layer). Before dropout: at the default scale
the network underfits rather than overfits. On three other split seeds (d = 32
and 128; d = 32 and 1024 for the clip) the held-out success MAE was 0.258 /
0.210 / 0.199 after 50 / 100 / 200 epochs at step 2e-3, 0.194 after 150 epochs
at 4e-3, and 0.192 with the clip, which also kept all six runs below the
per-food mean (0.215). Weight decay did not help. Doubling to 300 epochs is
within noise: over all seven widths, 0.197 against 0.197 on split seed 1 (every
width below that split's food mean, 0.230) and 0.193 against 0.203 on the
default seed (food mean 0.206), so 150 stays.
These numbers move with the food library, which sets the training targets: after
the grape, honeydew, cherry_tomato, pineapple and spinach refits, the default
seed put 1 of 7 widths below its food mean (nets 0.208-0.235 against 0.211) and
split seed 1 put 6 of 7 below (0.207-0.240 against 0.237); after the broccoli,
cantaloupe, lettuce and strawberry refits the default seed again put 1 of 7
below (0.196-0.222 against 0.216); after the apple, bell_pepper, cauliflower,
celery and kiwi refits it put 3 of 7 below (0.220-0.258 against 0.245), and the
ripe-banana baseline read 0.33 at d = 256 (8 of 24 attempts). At 8 instances x 1
seed a held-out MAE has a standard error near 0.017, so the default scale cannot
settle "below at every width". At 16 instances x 4 seeds
(`scripts/bench_featurize.py --num-instances 16 --num-seeds 4`, 192 held-out
instances, 4 seeds per target) the nets gave 0.200-0.220 against a food mean of
0.201 (2 of 7 below: d = 32 and 64) and a (food, background) cell mean of 0.191;
the widest ones came last (0.215 and 0.220 at 1024 and 2048): their held-out
curves bottom out near 0.19 around epoch 60-90 and rise after. The ripe-banana
baseline stayed <= 0.12 at every d, the probe 0.93-0.98. Early stopping on a
validation share of the training instances (train.val_fraction = 0.15) did not
help: 1 of 7 below at 16 x 4, 2 of 7 at the default scale (and a ripe-banana
baseline of 0.46 at d = 2048), so it stays off.
Dropout (train.dropout = 0.5) was measured against none at three scales. At
64 instances x 4 seeds (the fidelity scale, on one H200: `scripts/bench_featurize.py
--num-instances 64 --num-seeds 4 --set sim.chunk_size=8192`, 70-80 s) it put all
seven widths below the food mean (0.185-0.194 against 0.200) where none put six
(0.184-0.200; d = 128 at 0.2001, just above), with a ripe-banana baseline
<= 0.04 and a probe >= 0.90. At 16 x 4 on CPU the mean over widths fell from
0.208 to 0.203 (2 of 7 below either way); at the default 8 x 1 it was 0.243
either way (3 of 7 below), while the ripe-banana baseline's worst width fell
from 0.33 to 0.17; on split seed 1 at 8 x 1 it was 0.270 against 0.268 (1 and 2
of 7 below). Scaling the heads' Adam step by 64 / d (as maximal-update
parametrisation does for the output layer) did not help at 16 x 4 (0.209), so it
was not kept.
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
    cfg.train = config_dict.ConfigDict(
        dict(
            epochs=150,
            batch_size=32,
            learning_rate=4e-3,
            endpoint_weight=1.0,
            food_weight=2.0,
            clip_norm=1.0,
            val_fraction=0.0,  # early-stopping share of training instances (0: off)
            dropout=0.5,  # training-time dropout on the d features (0: none)
            channels=(16, 32, 32),
            hidden=256,
        )
    )
    cfg.sim = _sim_config()
    return cfg
