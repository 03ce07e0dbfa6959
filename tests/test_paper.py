"""`mjx-bite paper`: config resolution and the checks made before any compute."""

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
    ],
)
def test_bad_configs_fail_before_compute(changes, message):
    with pytest.raises(ValueError, match=message):
        paper.validate(paper.resolve(_config(**changes)))
