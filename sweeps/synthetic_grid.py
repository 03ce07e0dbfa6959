"""The published grids (alpha, epsilon, lambda) on the synthetic linear bandit."""

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling, load_sibling_module

PUBLISHED_AXES = load_sibling_module(__file__, "../configs/bandit.py").PUBLISHED_AXES


def get_config() -> config_dict.ConfigDict:
    cfg = config_dict.ConfigDict()
    cfg.base = load_sibling(__file__, "../configs/bandit.py")
    cfg.base.horizon = 1000
    cfg.algorithms = ("linucb", "egreedy")
    cfg.axes = config_dict.ConfigDict(dict(**PUBLISHED_AXES, dim=(32,)))
    cfg.num_seeds = 32
    cfg.seed = 0
    cfg.chunk_size = 0
    cfg.memory_budget_gb = 0.0
    cfg.num_checkpoints = 40
    cfg.plot_top = 3
    return cfg
