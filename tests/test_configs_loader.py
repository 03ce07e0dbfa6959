"""Config files with dotted overrides, as the CLI and the scripts load them."""

import pytest

from mjx_bite.configs_loader import load_with_overrides


def test_overrides_reach_the_config_and_a_typo_is_an_error():
    cfg = load_with_overrides(
        "sweeps/smoke.py", ["--config.num_seeds=3", "--config.base.horizon=7"]
    )
    assert cfg.num_seeds == 3 and cfg.base.horizon == 7
    assert load_with_overrides("sweeps/smoke.py").num_seeds == 16
    with pytest.raises(Exception, match="num_sedes"):
        load_with_overrides("sweeps/smoke.py", ["--config.num_sedes=3"])
    with pytest.raises(ValueError, match="not config overrides"):
        load_with_overrides("sweeps/smoke.py", ["--num_seeds=3"])


def test_featurizer_training_defaults_have_one_source():
    """The config's `train` is TrainConfig's defaults, dropout included, and
    overrides reach the typed spec."""
    from mjx_bite import specs
    from mjx_bite.perception.train import TrainConfig

    cfg = load_with_overrides("configs/featurizer.py")
    assert specs.featurizer_spec(cfg).train == TrainConfig()
    assert TrainConfig().dropout == 0.5
    cfg = load_with_overrides("configs/featurizer.py", ["--config.train.dropout=0.2"])
    assert specs.featurizer_spec(cfg).train == TrainConfig(dropout=0.2)


def test_until_touch_variant_is_the_controller_with_its_refitted_library():
    """configs/sim.py:until_touch drives the fork until touch and lays the fit's
    fields over the library; every other field of every entry stays as written."""
    import json
    import pathlib

    root = pathlib.Path(__file__).resolve().parents[1]
    fit = json.loads((root / "configs/fits/until_touch.json").read_text())
    base = load_with_overrides("configs/sim.py")
    cfg = load_with_overrides("configs/sim.py:until_touch")
    assert base.controller == "position" and cfg.controller == "until_touch"
    assert set(fit["foods"]) <= set(cfg.library) and fit["params"]
    for food in cfg.library:
        for field, value in cfg.library[food].items():
            if food in fit["foods"] and field in fit["params"]:
                assert value == fit["foods"][food][field]
            else:
                assert value == base.library[food][field], (food, field)
    # the protocol on the same simulation
    protocol = load_with_overrides("configs/protocol.py:until_touch")
    assert protocol.sim.to_dict() == cfg.to_dict()
    with pytest.raises(Exception, match="unknown variant .robot."):
        load_with_overrides("configs/sim.py:robot")


def test_paper_grid_variant_shows_one_pass_over_a_subset():
    full = load_with_overrides("sweeps/paper_grid.py")
    assert full.base.horizon == 24 * 5 and "phases" not in full.base.env
    assert (full.base.prior.form, full.base.prior.strength) == ("marginal", 1.0)
    cfg = load_with_overrides("sweeps/paper_grid.py:banana,banana_ripe")
    assert cfg.base.horizon == 48
    assert tuple(cfg.base.env.phases) == ((("banana", "banana_ripe"), 48),)
    with pytest.raises(Exception, match="foods must be among"):
        load_with_overrides("sweeps/paper_grid.py:carrot")
