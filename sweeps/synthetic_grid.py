"""The published grids (alpha, epsilon, lambda) on the synthetic linear bandit."""

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling, load_sibling_module

PUBLISHED_AXES = load_sibling_module(__file__, "../configs/bandit.py").PUBLISHED_AXES


def get_config() -> config_dict.ConfigDict:
    cfg = load_sibling(__file__, "../configs/sweep.py")  # seeds, chunks, plots
    cfg.base = load_sibling(__file__, "../configs/bandit.py")
    cfg.base.horizon = 1000
    cfg.algorithms = ("linucb", "egreedy")
    cfg.axes = config_dict.ConfigDict(dict(**PUBLISHED_AXES, dim=(32,)))
    return cfg
