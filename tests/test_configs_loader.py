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
