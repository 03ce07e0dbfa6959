"""Run settings of a sweep file (seeds, chunking, what is reported)."""

from ml_collections import config_dict


def get_config() -> config_dict.ConfigDict:
    cfg = config_dict.ConfigDict()
    cfg.num_seeds = 32  # seeds per grid point (the same seeds at every point)
    cfg.seed = 0  # base seed: learner s gets fold_in(key(seed), s)
    cfg.chunk_size = 0  # learners per chunk; 0: sized from the memory budget
    cfg.memory_budget_gb = 0.0  # GiB; 0: half the accelerator memory, 2 GiB on CPU
    cfg.num_checkpoints = 40  # log-spaced rounds at which regret is reported
    cfg.plot_top = 3  # lowest-regret settings per algorithm and d in the plot
    return cfg
