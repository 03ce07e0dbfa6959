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
