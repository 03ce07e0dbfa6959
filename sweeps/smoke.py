"""A sweep that runs in seconds on a CPU: a few settings of both learners."""

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling


def get_config() -> config_dict.ConfigDict:
    cfg = load_sibling(__file__, "../configs/sweep.py")  # seeds, chunks, plots
    cfg.base = load_sibling(__file__, "../configs/bandit.py")
    cfg.base.horizon = 500
    cfg.algorithms = ("linucb", "egreedy")
    cfg.axes = config_dict.ConfigDict(
        dict(alpha=(0.05, 0.5), reg=(1.0,), epsilon=(0.0, 0.1), dim=(16,))
    )
    cfg.num_seeds = 16
    cfg.num_checkpoints = 30
    cfg.plot_top = 2
    return cfg
