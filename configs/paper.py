"""The whole study (`mjx-bite paper`): simulate, featurize, sweep, protocol, OPE.

`scale="cpu"` (default) is the embedded default that finishes on a 2-core CPU:
a small outcome table, widths d <= 128, a reduced grid and seed count.
`--config.scale=full` applies the nested `full` values on top: the
fidelity-scale table, every width up to 2048, the published grids, >= 256 seeds
and the protocol at d = 2048 (for a GPU).
"""

from ml_collections import config_dict

from mjx_bite.configs_loader import load_sibling, load_sibling_module

PUBLISHED_AXES = load_sibling_module(__file__, "bandit.py").PUBLISHED_AXES


def get_config() -> config_dict.ConfigDict:
    cfg = config_dict.ConfigDict()
    cfg.scale = "cpu"
    cfg.sim = load_sibling(__file__, "sim.py")
    featurizer = load_sibling(__file__, "featurizer.py")
    del featurizer["sim"]  # the study's one `sim` is used by every stage
    featurizer.dims = (32, 64, 128)
    cfg.featurizer = featurizer
    protocol = load_sibling(__file__, "protocol.py")
    for key in ("sim", "featurizer"):
        if key in protocol:
            del protocol[key]
    protocol.frontier.num_seeds = 200  # CPU default; 1000 at full scale
    cfg.protocol = protocol
    sweep = load_sibling(__file__, "../sweeps/paper_grid.py")
    # The sweep's own featurizer (trained without its unseen foods) trains only
    # the widths it sweeps; the featurize stage trains and reports every width.
    sweep.base.env.featurizer.dims = (32, 128)
    del sweep.base.env["sim"]  # filled with the study's `sim` when run
    # Reduced grid for the CPU default (the published grid with scale=full).
    sweep.axes.alpha = (0.01, 0.05, 0.5)
    sweep.axes.epsilon = (0.0, 0.1)
    sweep.axes.reg = (1.0, 100.0)
    sweep.axes.dim = (32, 128)
    sweep.num_seeds = 16
    sweep.base.horizon = 120  # one pass over the 120 unseen instances (8 per cell)
    cfg.sweep = sweep
    cfg.ope = config_dict.ConfigDict(
        dict(sizes=(100, 300, 1000, 3000), num_reps=200, seed=0)
    )
    all_dims = (32, 64, 128, 256, 512, 1024, 2048)
    swept_dims = (32, 128, 512, 2048)
    cfg.full = config_dict.ConfigDict(
        dict(
            sim=dict(num_instances=64, num_seeds=4, chunk_size=8192),
            featurizer=dict(dims=all_dims),
            sweep=dict(
                # one pass over the 960 unseen instances (64 per food and background)
                base=dict(horizon=960, env=dict(featurizer=dict(dims=swept_dims))),
                axes=dict(**PUBLISHED_AXES, dim=swept_dims),
                num_seeds=256,
            ),
            protocol=dict(dim=2048, num_seeds=1000, frontier=dict(num_seeds=1000)),
            ope=dict(sizes=(100, 300, 1000, 3000, 10000), num_reps=1000),
        )
    )
    return cfg
