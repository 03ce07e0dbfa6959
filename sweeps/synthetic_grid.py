"""The published grids (alpha, epsilon, lambda) on the synthetic linear bandit."""

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling


def get_config() -> config_dict.ConfigDict:
    cfg = config_dict.ConfigDict()
    cfg.base = load_sibling(__file__, "../configs/bandit.py")
    cfg.base.horizon = 1000
    cfg.algorithms = ("linucb", "egreedy")
    cfg.axes = config_dict.ConfigDict(
        dict(
            alpha=(0.001, 0.005, 0.01, 0.05, 0.1, 0.5),
            epsilon=(0.0, 0.1, 0.2, 0.3, 0.4, 0.5),
            reg=(0.001, 0.01, 0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0),
            dim=(32,),
        )
    )
    cfg.num_seeds = 32
    cfg.seed = 0
    cfg.chunk_size = 0
    cfg.memory_budget_gb = 0.0
    cfg.num_checkpoints = 40
    cfg.plot_top = 3
    return cfg
