"""Background contact physics: config defaults, validation, and the override path."""

import numpy as np
import pytest

from mjx_bite import specs
from mjx_bite.sim import scene as scene_lib
from tests.modules import REPO, load_module


def sim_config():
    return load_module(REPO / "configs/sim.py", "sim_config_bg").get_config()


def test_config_defaults_are_the_library_backgrounds():
    cfg = sim_config()
    assert specs.background_physics(cfg) == scene_lib.DEFAULT_BACKGROUNDS
    *_, params_cfg, _ = specs.sim_spec(cfg)
    default = scene_lib.background_arrays()
    for name, value in params_cfg.backgrounds.items():
        np.testing.assert_array_equal(value, default[name])


def test_an_override_reaches_the_rollout_parameters():
    cfg = sim_config()
    cfg.background_physics.lettuce.friction_scale = 2.0
    cfg.background_physics.lettuce.solref = (0.005, 1.0)
    cfg.background_physics.isolated.give = 0.002
    _, _, params, _ = specs.sim_spec(cfg)
    lettuce = scene_lib.BACKGROUNDS.index("lettuce")
    isolated = scene_lib.BACKGROUNDS.index("isolated")
    assert params.backgrounds["friction_scale"][lettuce] == 2.0
    np.testing.assert_allclose(params.backgrounds["solref"][lettuce], (0.005, 1.0))
    assert params.backgrounds["give"][isolated] == pytest.approx(0.002)
    # the other backgrounds keep their defaults
    wall = scene_lib.BACKGROUNDS.index("wall")
    default = scene_lib.background_arrays()
    for key, value in params.backgrounds.items():
        np.testing.assert_array_equal(value[wall], default[key][wall])


def _entries():
    return {n: bg._asdict() for n, bg in scene_lib.DEFAULT_BACKGROUNDS.items()}


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda e: e.update(marble=e["isolated"]), r"unknown \['marble'\]"),
        (lambda e: e.pop("wall"), r"missing \['wall'\]"),
        (lambda e: e["lettuce"].pop("give"), r"'lettuce'.*missing \['give'\]"),
        (lambda e: e["lettuce"].update(stiffness=1.0), r"unknown \['stiffness'\]"),
        (lambda e: e["wall"].update(solref=(0.0, 1.0)), r"'wall'.*solref"),
        (lambda e: e["wall"].update(solimp=(0.9, 1.5, 0.001)), r"'wall'.*solimp"),
        (lambda e: e["isolated"].update(friction_scale=0.0), r"friction_scale"),
        (lambda e: e["lettuce"].update(give=-0.001), r"'lettuce'.*give"),
        (lambda e: e["lettuce"].update(give=0.05), r"'lettuce'.*give"),
    ],
)
def test_bad_background_physics_is_named(edit, message):
    entries = _entries()
    edit(entries)
    with pytest.raises(ValueError, match=message):
        scene_lib.make_backgrounds(entries)
