"""scripts/apply_fit.py: a calibration fit lands in configs/foods.py, nothing else."""

import re

import pytest

from tests.modules import REPO, load_module


def test_fit_replaces_only_fitted_values(tmp_path):
    apply_fit = load_module(REPO / "scripts/apply_fit.py", "apply_fit_script")
    source = (REPO / "configs/foods.py").read_text()
    fit = {
        "carrot": dict(pen_pressure=7.25e6, shaft_shear=512.3, bearing=1.0e5,
                       support=0.31, damage_len=0.0123, friction=0.55),
    }  # fmt: skip
    new = apply_fit.apply_fit(source, fit)
    path = tmp_path / "foods.py"
    path.write_text(new)
    before = load_module(REPO / "configs/foods.py", "foods_before").FOODS
    after = load_module(path, "foods_after").FOODS
    for name, value in fit["carrot"].items():
        assert after["carrot"][name] == pytest.approx(value, rel=1e-3)
    for key in ("shape", "half_size", "density"):
        assert after["carrot"][key] == before["carrot"][key]
    assert {k: v for k, v in after.items() if k != "carrot"} == {
        k: v for k, v in before.items() if k != "carrot"
    }
    with pytest.raises(ValueError, match="durian"):
        apply_fit.apply_fit(source, {"durian": fit["carrot"]})


def test_fit_adds_a_fitted_optional_field(tmp_path):
    apply_fit = load_module(REPO / "scripts/apply_fit.py", "apply_fit_script")
    # a library whose entries all leave strength_spread at its default
    source = re.sub(
        r"^ +strength_spread=.*\n",
        "",
        (REPO / "configs/foods.py").read_text(),
        flags=re.M,
    )
    (tmp_path / "before.py").write_text(source)
    before = load_module(tmp_path / "before.py", "foods_before").FOODS["kiwi"]
    fit = {"kiwi": {**before, "strength_spread": 0.9, "friction": 0.123}}
    path = tmp_path / "foods.py"
    path.write_text(apply_fit.apply_fit(source, fit, ("strength_spread",)))
    after = load_module(path, "foods_after").FOODS["kiwi"]
    assert after == {**before, "strength_spread": 0.9}  # friction was not fitted
