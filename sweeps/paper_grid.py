"""The published grids on the simulator: unseen bananas, apple and grape.

Learners see contexts of the unseen foods only (the featurizer was trained
without them), warm-started from uniformly logged attempts on the seen foods
(each action's failure rate there: prior form "marginal").
CPU-sized by default; the published scale by override, e.g.
--config.num_seeds=256 --config.axes.dim='(32, 128, 512, 2048)'. A variant names
a subset of the unseen foods to show (one pass over its instances), e.g.
`sweeps/paper_grid.py:grape` or `sweeps/paper_grid.py:banana,banana_ripe`: where
a warm start helps and where it costs (docs/protocol.md).
"""

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling, load_sibling_module

PUBLISHED_AXES = load_sibling_module(__file__, "../configs/bandit.py").PUBLISHED_AXES

UNSEEN = ("banana", "banana_unripe", "banana_ripe", "apple", "grape")


def get_config(variant: str | None = None) -> config_dict.ConfigDict:
    """The grid over every unseen food, or (variant "f1,f2,...") over some."""
    shown = UNSEEN if variant is None else tuple(variant.split(","))
    unknown = [f for f in shown if f not in UNSEEN]
    if unknown or not shown:
        raise ValueError(
            f"paper grid variant {variant!r}: foods must be among {UNSEEN}"
        )
    cfg = load_sibling(__file__, "../configs/sweep.py")  # seeds, chunks, plots
    cfg.base = load_sibling(__file__, "../configs/bandit.py")
    # one pass over the shown instances at the CPU default (foods x 3 backgrounds
    # x 8 instances; the published study made one pass over 1681 logged rows)
    one_pass = 24 * len(shown)
    cfg.base.horizon = one_pass
    # Warm start: each action's failure rate on the seen foods, as 1 attempt per
    # arm. A prior that knows the seen foods (weighted, published) costs regret
    # here at every strength tried: it is right on apple and grape but wrong on
    # the three bananas, as the seen foods were on the robot (docs/protocol.md).
    # --config.base.prior.form=none starts cold; the robot protocol's default is
    # --config.base.prior.form=weighted --config.base.prior.strength=40.
    cfg.base.prior.form = "marginal"
    cfg.base.prior.strength = 1.0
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
    if variant is not None:  # one phase of the subset (default: every unseen food)
        cfg.base.env.phases = ((shown, one_pass),)
    cfg.algorithms = ("linucb", "egreedy")
    cfg.axes = config_dict.ConfigDict(dict(**PUBLISHED_AXES, dim=(32, 128)))
    return cfg
