"""A sweep that runs in seconds on a CPU: a few settings of both learners."""

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling


def get_config() -> config_dict.ConfigDict:
    cfg = config_dict.ConfigDict()
    cfg.base = load_sibling(__file__, "../configs/bandit.py")
    cfg.base.horizon = 500
    cfg.algorithms = ("linucb", "egreedy")
    cfg.axes = config_dict.ConfigDict(
        dict(alpha=(0.05, 0.5), reg=(1.0,), epsilon=(0.0, 0.1), dim=(16,))
    )
    cfg.num_seeds = 16
    cfg.seed = 0
    cfg.chunk_size = 0  # 0: sized from the memory budget
    cfg.memory_budget_gb = 0.0  # 0: half the accelerator memory, 2 GiB on CPU
    cfg.num_checkpoints = 30
    cfg.plot_top = 2
    return cfg
