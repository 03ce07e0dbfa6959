"""`mjx-bite paper`: config resolution and the checks made before any compute."""

import pandas as pd
import pytest

from mjx_bite.commands import paper
from mjx_bite.configs_loader import load_config_file


def _config(**changes):
    cfg = load_config_file("configs/paper.py")
    cfg.unlock()
    for dotted, value in changes.items():
        *path, leaf = dotted.split(".")
        node = cfg
        for part in path:
            node = node[part]
        node[leaf] = value
    return cfg


def test_one_sim_everywhere_and_full_scale():
    stages = paper.resolve(_config())
    assert stages["featurize"].sim == stages["simulate"]
    assert stages["sweep"].base.env.sim == stages["simulate"]
    assert stages["protocol"].sim == stages["simulate"]
    paper.validate(stages)
    full = paper.resolve(_config(scale="full"))
    assert full["simulate"].num_instances == 64 and full["protocol"].dim == 2048
    assert max(full["sweep"].axes.dim) == 2048
    paper.validate(full)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"scale": "huge"}, "scale"),
        ({"sweep.axes.dim": (32, 100)}, "featurizer width"),
        ({"protocol.dim": 100}, "featurizer width"),
        ({"protocol.phases": (("durian", 3),)}, "durian|phases"),
        ({"sweep.axes.alpha": (-1.0,)}, "alpha"),
        ({"sweep.base.options.update_form": "fused"}, "update_form"),
        ({"sim.tip_resistance": "normal"}, "tip_resistance"),
    ],
)
def test_bad_configs_fail_before_compute(changes, message):
    with pytest.raises(ValueError, match=message):
        paper.validate(paper.resolve(_config(**changes)))


def test_report_reads_the_warm_start_beliefs(tmp_path):
    from mjx_bite.analysis.tables import SUMMARY_COLUMNS
    from mjx_bite.constants import ACTION_NAMES
    from mjx_bite.protocol import BELIEF_COLUMNS
    from mjx_bite.protocol import SUMMARY_COLUMNS as PS

    (tmp_path / "sweep").mkdir()
    (tmp_path / "protocol").mkdir()
    sweep = pd.DataFrame(
        [dict.fromkeys(SUMMARY_COLUMNS, 1.0) for _ in range(2)]
    ).assign(algorithm=["linucb", "uniform"], dim=32, horizon=100)
    sweep.to_csv(tmp_path / "sweep" / "summary.csv", index=False)
    proto = pd.DataFrame([dict.fromkeys(PS, 0.5)]).assign(algorithm="linucb")
    proto.to_csv(tmp_path / "protocol" / "protocol_summary.csv", index=False)
    text = paper.report(tmp_path, {}, {"simulate": 1.0})
    assert "warm start predicted" not in text  # no beliefs file: no warm start
    beliefs = pd.DataFrame(
        [
            dict(
                zip(
                    BELIEF_COLUMNS,
                    ("banana_ripe", a, 0.7 - 0.1 * i, 0.1, 0.05, 250 + i),
                )
            )
            for i, a in enumerate(ACTION_NAMES)
        ]
    )
    beliefs.to_csv(tmp_path / "protocol" / "prior_beliefs.csv", index=False)
    text = paper.report(tmp_path, {}, {"simulate": 1.0})
    assert "VS0 at 0.70 and TA0 at 0.30" in text
    assert "weighing as 250-255 attempts" in text
    assert "| banana_ripe | TA90 |" in text
