"""Robot protocol config (`mjx-bite protocol`): schedule, learners, scale.

The nested `sim` (configs/sim.py) fixes the outcome table and `featurizer`
(configs/featurizer.py, its own nested sim removed: the protocol's `sim` is the
one used) the contexts, so `--config.sim.num_instances=...` and
`--config.featurizer.train.epochs=...` reach both stages. CPU default d = 128;
full scale (GPU): --config.dim=2048. `configs/protocol.py:until_touch` runs it on
the until_touch simulation (configs/sim.py:until_touch).
"""

import pathlib

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling

_HERE = pathlib.Path(__file__).resolve().parent


def get_config(variant: str | None = None) -> config_dict.ConfigDict:
    """Default protocol settings (the published robot experiment).

    variant: the simulation's (configs/sim.py), e.g. "until_touch" for the robot's
    controller with the library refitted under it.
    """
    cfg = config_dict.ConfigDict()
    if (_HERE / "sim.py").exists():
        cfg.sim = load_sibling(__file__, "sim.py", variant)
    if (_HERE / "featurizer.py").exists():
        featurizer = load_sibling(__file__, "featurizer.py")
        if "sim" in featurizer:
            del featurizer["sim"]
        cfg.featurizer = featurizer
    # (food, attempts): unseen under-ripe banana, ripe banana, carrot, ripe banana.
    cfg.phases = (
        ("banana_unripe", 27),
        ("banana_ripe", 27),
        ("carrot", 5),
        ("banana_ripe", 5),
    )
    # Instances the schedule shows: the robot experiment fed items from a plate,
    # and its figures (the banana calibration targets) are plate figures.
    cfg.backgrounds = ("isolated",)
    cfg.learners = (
        config_dict.ConfigDict(dict(algorithm="linucb", alpha=0.05, epsilon=0.0)),
        config_dict.ConfigDict(dict(algorithm="egreedy", alpha=0.0, epsilon=0.0)),
        config_dict.ConfigDict(dict(algorithm="egreedy", alpha=0.0, epsilon=0.1)),
    )
    cfg.reg = 100.0
    cfg.dim = 128  # context width d (2048 at full scale); must be a featurizer dim
    cfg.num_seeds = 1000
    cfg.seed = 0
    # Warm start from uniformly logged attempts on seen foods (its one flag, see
    # docs/protocol.md): form "weighted" | "marginal" | "published" | "none";
    # strength = attempts per arm it weighs as (inf: as logged, ~200-290 per arm
    # here). Weighted at 40 is a setting on the frontier that meets the robot's
    # figures; --config.prior.form=published is the original code's warm start.
    cfg.prior = config_dict.ConfigDict(dict(form="weighted", strength=40.0))
    cfg.prior_rows_per_instance = 1
    # "pass": every attempt is a new item (each instance once per pass, a new view
    # each pass); "replacement": instances drawn uniformly, view 0
    cfg.sampling = "pass"
    cfg.memory_budget_gb = 0.0  # per chunk; 0: half the device memory
    # The frontier (DIR/protocol_frontier.csv, .png): every prior form x strength x
    # learner below on the same seeds; forms=() skips it.
    cfg.frontier = config_dict.ConfigDict(
        dict(
            forms=("published", "weighted", "marginal", "none"),
            strengths=(1.0, 3.0, 10.0, 30.0, 40.0, 100.0, float("inf")),
            learners=tuple(
                config_dict.ConfigDict(dict(algorithm=a, alpha=al, epsilon=e, gamma=g))
                for a, al, e, g in (
                    ("linucb", 0.05, 0.0, 1.0),
                    ("linucb", 0.3, 0.0, 1.0),
                    ("egreedy", 0.0, 0.0, 1.0),
                    ("egreedy", 0.0, 0.1, 1.0),
                    ("dlinucb", 0.05, 0.0, 0.9),
                    ("lints", 0.05, 0.0, 1.0),
                )
            ),
            num_seeds=1000,
        )
    )
    return cfg
