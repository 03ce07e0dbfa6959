"""Closed loop on the simulator: learners' actions run as MJX rollouts each round.

The paper grid's environment (unseen foods, warm start) with env.name = "live":
every round executes the chosen action of every learner as a skewering attempt.
noise = "fresh" gives each round new execution noise; "table" re-runs the
outcome table's noise seeds (then results equal the "table" env's up to
round-off). scripts/live_vs_table.py runs this next to the table env and
compares. CPU-sized by default (a few hundred rollouts); on a GPU raise
--config.num_seeds and --config.base.horizon.
"""

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling


def get_config() -> config_dict.ConfigDict:
    cfg = load_sibling(__file__, "paper_grid.py")
    cfg.base.horizon = 16
    cfg.base.env.name = "live"
    cfg.base.env.noise = "fresh"
    cfg.algorithms = ("linucb", "egreedy")
    cfg.axes = config_dict.ConfigDict(
        dict(alpha=(0.05,), reg=(100.0,), epsilon=(0.1,), dim=(32,))
    )
    cfg.num_seeds = 8
    cfg.num_checkpoints = 8
    cfg.plot_top = 2
    return cfg
