"""LinUCB against discounted LinUCB and LinTS over a grid of gamma and alpha.

The synthetic linear bandit is stationary, so this sweep shows what discounting
costs where nothing drifts (scripts/bench_drift.py measures what it buys on a
stream whose best arm switches). `--config.axes.gamma='(0.9, 0.99)'` etc.
"""

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling


def get_config() -> config_dict.ConfigDict:
    cfg = load_sibling(__file__, "../configs/sweep.py")  # seeds, chunks, plots
    cfg.base = load_sibling(__file__, "../configs/bandit.py", "dlinucb")
    cfg.base.horizon = 1000
    cfg.algorithms = ("linucb", "dlinucb", "degreedy", "lints")
    cfg.axes = config_dict.ConfigDict(
        dict(alpha=(0.05, 0.1, 0.5), gamma=(0.95, 0.98, 0.99, 1.0), dim=(32,))
    )
    return cfg
