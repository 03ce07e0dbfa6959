"""Base config of one learner on one environment (the unit a sweep varies)."""

from ml_collections import config_dict

# The published study's grids (Gordon et al., IROS 2020).
PUBLISHED_AXES = dict(
    alpha=(0.001, 0.005, 0.01, 0.05, 0.1, 0.5),
    epsilon=(0.0, 0.1, 0.2, 0.3, 0.4, 0.5),
    reg=(0.001, 0.01, 0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0),
)


VARIANTS = ("linucb", "egreedy", "dlinucb", "degreedy", "lints")


def get_config(variant: str = "linucb") -> config_dict.ConfigDict:
    """Variants: linucb | egreedy | dlinucb | degreedy | lints (the algorithm; all
    share every field; gamma is read by dlinucb / degreedy, and lints reads alpha
    as its posterior scale v)."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; choose from {VARIANTS}")
    cfg = config_dict.ConfigDict()
    cfg.algorithm = variant
    cfg.num_arms = 6
    cfg.dim = 32  # raw feature width d (the learner adds the bias feature)
    cfg.horizon = 1000
    # Published tuning: alpha 0.05, epsilon 0 (greedy), lambda 1000 in the final study.
    # gamma: discount per round of dlinucb / degreedy, in (0, 1]; 1 = no discount.
    gamma = 0.98 if variant in ("dlinucb", "degreedy") else 1.0
    cfg.hparams = config_dict.ConfigDict(
        dict(alpha=0.05, reg=1.0, epsilon=0.0, gamma=gamma)
    )
    # update_form (LinUCB only): "auto" | "set" | "add" | "deferred" (README, Numerics)
    cfg.options = config_dict.ConfigDict(
        dict(
            bias=True,
            importance_weighted=True,
            refactor=False,
            refresh_every=256,
            update_form="auto",
        )
    )
    # Warm start from the environment's earlier data (its one flag): form
    # "weighted" | "published" | "none"; strength = attempts per arm it weighs as.
    cfg.prior = config_dict.ConfigDict(dict(form="none", strength=float("inf")))
    cfg.env = config_dict.ConfigDict(
        dict(name="synthetic", seed=0, pool_size=512, scale=4.0)
    )
    return cfg
