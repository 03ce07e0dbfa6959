"""scripts/sim_report.py: the acceptance numbers of a simulated table."""

import numpy as np
import pandas as pd
import pytest

from mjx_bite.analysis import fidelity
from mjx_bite.constants import ROBOT_FORCE
from mjx_bite.outcome_table import OutcomeTable, load_table, save_table
from tests.modules import REPO, load_module

sim_report = load_module(REPO / "scripts/sim_report.py", "sim_report_script")


@pytest.fixture(scope="module")
def real() -> pd.DataFrame:
    return pd.read_csv(sim_report.REAL)


def test_the_real_table_against_itself_has_no_error(real):
    res = sim_report.compare(real.copy(), real)
    assert res["mae_pooled"] == 0.0
    assert res["mae_per_background"] == 0.0
    assert set(res["mae_by_pitch"]) == {"VS", "TV", "TA"}
    assert all(v == 0.0 for v in res["mae_by_pitch"].values())
    assert (res["mae_by_background_pitch"].to_numpy() == 0.0).all()
    assert len(res["best_pitch_right"]) == 16
    assert all(res["best_pitch_right"].values())


def test_an_always_successful_ta_moves_only_the_ta_error(real):
    sim = real.copy()
    ta = sim.pitch == "TA"
    sim.loc[ta, "successes"] = sim.loc[ta, "trials"]
    res = sim_report.compare(sim, real)

    # by hand: pooled over backgrounds, each (food, roll) TA cell's error is
    # 1 - its real rate; VS and TV cells are untouched
    cells = real[real.pitch == "TA"].groupby(["food", "roll_deg"])
    rate = cells.successes.sum() / cells.trials.sum()
    expected_ta = float(np.mean(1.0 - rate))
    n_cells = real.groupby(["food", "pitch", "roll_deg"]).ngroups
    assert res["mae_by_pitch"]["TA"] == pytest.approx(expected_ta)
    assert res["mae_by_pitch"]["VS"] == 0.0 and res["mae_by_pitch"]["TV"] == 0.0
    assert res["mae_pooled"] == pytest.approx(expected_ta * len(rate) / n_cells)
    per_bg = res["mae_by_background_pitch"]
    assert (per_bg[["VS", "TV"]].to_numpy() == 0.0).all()
    assert (per_bg["TA"] > 0.0).all()

    # TA is now every food's best simulated pitch: right only where the real
    # TA (its better roll) is within 0.09 of the real best pitch
    best = real.groupby(["food", "pitch", "roll_deg"])[["successes", "trials"]].sum()
    best = (best.successes / best.trials).groupby(["food", "pitch"]).max().unstack()
    for food, ok in res["best_pitch_right"].items():
        assert ok == bool(best.loc[food].max() - best.loc[food, "TA"] <= 0.09), food

    text = sim_report.markdown(res)
    assert f"TA {expected_ta:.3f}" in text
    assert "## MAE per background and pitch" in text


def test_background_means_ta_isolated_and_the_baseline_comparison(real):
    sim = real.copy()
    ta_iso = (sim.pitch == "TA") & (sim.background == "isolated")
    sim.loc[ta_iso, "successes"] = 0
    res = sim_report.compare(sim, real)
    base = sim_report.compare(real.copy(), real)
    assert res["ta_isolated"]["sim"] == 0.0
    assert res["ta_isolated"]["real"] == pytest.approx(base["ta_isolated"]["sim"])
    # only the isolated background's mean moves
    moved = res["background_mean"].sim - base["background_mean"].sim
    assert moved["isolated"] < 0.0
    assert (moved.drop("isolated") == 0.0).all()
    text = sim_report.comparison_table(base, res)
    assert f"| TA isolated (robot {res['ta_isolated']['real']:.2f}) |" in text
    assert "| pooled MAE | 0.000 |" in text
    n = sum(res["best_pitch_right"].values())
    assert f"| best pitch right | 16 | {n} | {n - 16:+d} |" in text
    assert f"TA isolated: sim 0.000, robot {res['ta_isolated']['real']:.3f}" in (
        sim_report.markdown(res)
    )


def _table(food_names, forces_n):
    """An OutcomeTable with one isolated and one wall row per food whose haptic
    force norm peaks at forces_n[f] (isolated) and 100 N (wall)."""
    n = 2 * len(food_names)
    haptic = np.zeros((n, 6, 2, 64, 6), np.float32)
    for f, peak in enumerate(forces_n):
        haptic[2 * f, :, :, 10, :3] = np.array([0.6, 0.0, 0.8]) * peak
        haptic[2 * f + 1, :, :, 10, 2] = 100.0
    zeros = np.zeros((n, 6, 2), np.float32)
    return OutcomeTable(
        success=zeros > 0, valid=zeros == 0,
        food=np.repeat(np.arange(len(food_names), dtype=np.int32), 2),
        background=np.tile(np.array([0, 1], np.int32), len(food_names)),
        shape=np.zeros(n, np.int32), half_size=np.full((n, 3), 0.01, np.float32),
        yaw=np.zeros(n, np.float32), xy=np.zeros((n, 2), np.float32),
        peak_axial_force=zeros, embedded_depth=zeros, insertion_slip=zeros,
        haptic=haptic, food_names=tuple(food_names),
    )  # fmt: skip


def test_peak_forces_of_isolated_rows_against_the_robot_list(real, tmp_path):
    target = ROBOT_FORCE["apple"]
    table = _table(["apple", "carrot"], [target * 1.4, ROBOT_FORCE["carrot"] / 2])
    forces = sim_report.peak_forces(table)
    assert forces.loc["apple", "VS0"] == pytest.approx(target * 1.4, rel=1e-5)
    assert (forces.loc["carrot"] < 100.0).all()  # the wall row is left out
    text = sim_report.force_table({"t": forces})
    assert "| apple | 11.75 | 16.4 / 16.4 | yes |" in text
    assert "| carrot | 22.49 | 11.2 / 11.2 | no |" in text
    assert "| grape | 9.07 | - |  |" in text

    # report(): the folder's CSV and table, the baseline's comparison
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        real.to_csv(tmp_path / name / "skewer_outcomes.csv", index=False)
    save_table(tmp_path / "b" / "outcome_table.npz", table)
    res, text = sim_report.report(tmp_path / "b", baseline=tmp_path / "a")
    assert res["mae_pooled"] == 0.0
    assert "## Baseline vs this table" in text
    assert "| food | robot list N | this table VS0 / VS90 N |" in text
    with pytest.raises(ValueError, match="skewer_outcomes.csv not found"):
        sim_report.report(tmp_path / "missing")


def test_cut_force_and_trip_shares_and_their_report(real, tmp_path):
    table = _table(["apple", "carrot"], [5.0, 5.0])
    cut = np.zeros_like(table.peak_axial_force)
    cut[0] = 11.0  # apple, isolated: every action, every seed
    cut[1] = 99.0  # apple, wall: left out of the isolated median
    tripped = np.zeros(cut.shape, bool)
    tripped[0, 0] = True  # apple isolated VS0, both seeds
    tripped[1, 0, 0] = True  # apple wall VS0, one seed
    tripped[2, 5] = True  # carrot isolated TA90, both seeds ...
    valid = table.valid.copy()
    valid[2, 5, 1] = False  # ... one of them NaN: not counted
    table = table._replace(peak_axial_force=cut, tripped=tripped, valid=valid)
    forces = sim_report.peak_forces(table, "cut")
    assert forces.loc["apple", "VS0"] == pytest.approx(11.0)
    assert forces.loc["carrot", "VS0"] == 0.0
    assert sim_report.peak_forces(table).loc["apple", "VS0"] == pytest.approx(5.0)
    with pytest.raises(ValueError, match="force measure 'peak'"):
        sim_report.peak_forces(table, "peak")
    trips = fidelity.trip_shares(table)
    assert trips.loc["apple", "VS0"] == pytest.approx(3 / 4)  # 3 of 4 attempts
    assert trips.loc["apple", "TV0"] == 0.0
    assert trips.loc["carrot", "TA90"] == pytest.approx(1 / 3)  # NaN seed left out
    assert trips.loc["apple", "isolated, all actions"] == pytest.approx(2 / 12)
    assert trips.loc["carrot", "isolated, all actions"] == pytest.approx(1 / 11)
    assert fidelity.trip_shares(table._replace(tripped=None)) is None

    # saved and loaded with the table; an old table without it loads as None
    (tmp_path / "b").mkdir()
    real.to_csv(tmp_path / "b" / "skewer_outcomes.csv", index=False)
    save_table(tmp_path / "b" / "outcome_table.npz", table)
    assert load_table(tmp_path / "b" / "outcome_table.npz").tripped.sum() == 5
    _, text = sim_report.report(tmp_path / "b")
    assert "## Share of attempts that tripped" in text
    assert "| apple | 0.75 | 0.00 |" in text
    assert "the tines' cutting resistance" in text
    save_table(tmp_path / "b" / "outcome_table.npz", table._replace(tripped=None))
    assert load_table(tmp_path / "b" / "outcome_table.npz").tripped is None
    _, text = sim_report.report(tmp_path / "b")
    assert "tripped" not in text
