"""The published grids on the simulator: unseen bananas, apple and grape.

Learners see contexts of the unseen foods only (the featurizer was trained
without them), warm-started from uniformly logged attempts on the seen foods.
CPU-sized by default; the published scale by override, e.g.
--config.num_seeds=256 --config.axes.dim='(32, 128, 512, 2048)'.
"""

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling, load_sibling_module

PUBLISHED_AXES = load_sibling_module(__file__, "../configs/bandit.py").PUBLISHED_AXES

UNSEEN = ("banana", "banana_unripe", "banana_ripe", "apple", "grape")


def get_config() -> config_dict.ConfigDict:
    cfg = load_sibling(__file__, "../configs/sweep.py")  # seeds, chunks, plots
    cfg.base = load_sibling(__file__, "../configs/bandit.py")
    # one pass over the unseen instances at the CPU default (5 foods x 3 backgrounds
    # x 8 instances; the published study made one pass over 1681 logged rows)
    cfg.base.horizon = 120
    # the protocol's default warm start (configs/protocol.py): weighted, as 40
    # attempts per arm; --config.base.prior.form=none starts cold
    cfg.base.prior.form = "weighted"
    cfg.base.prior.strength = 40.0
    featurizer = load_sibling(__file__, "../configs/featurizer.py")
    sim = featurizer.sim
    del featurizer["sim"]
    featurizer.unseen = UNSEEN
    cfg.base.env = config_dict.ConfigDict(
        dict(
            name="table",
            sim=sim,
            featurizer=featurizer,
            show="unseen",
            seed=0,
        )
    )
    cfg.algorithms = ("linucb", "egreedy")
    cfg.axes = config_dict.ConfigDict(dict(**PUBLISHED_AXES, dim=(32, 128)))
    return cfg
