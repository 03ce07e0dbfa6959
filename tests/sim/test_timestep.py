"""Convergence in the time step and the calibration script's smoke run (slow)."""

import subprocess
import sys
import types

import jax
import numpy as np
import pytest

from mjx_bite import outcomes, sim
from tests.modules import REPO, load_module


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["position", "until_touch"])
def test_halving_dt_changes_pooled_success_little(library, sim_params, controller):
    """Same instances and noise keys at dt = 2 ms and 1 ms (common random numbers).

    Beyond the pooled rate, each pitch's rate and the share of attempts whose
    outcome flips are checked: at dt = 4.5 ms the pooled rate moved by 0.006 but
    11% of attempts flipped, nearly all TV and TA (1 ms: 1.5%). Under
    until_touch with a full-rate wait (wait_stride 1) TV moved by 0.053; with
    the default stride 2 the wait runs 4 ms steps at dt = 2 ms and 2 ms at 1 ms,
    and every bound holds.
    """
    sim_params = sim_params._replace(
        controller=sim.controller.make_controller(controller)
    )
    rates, tables = [], []
    for dt in (0.002, 0.001):
        spec = outcomes.TableSpec(
            scene=sim.SceneSpec(dt=dt),
            foods=tuple(library),
            num_instances=1,
            num_seeds=1,
            seed=7,
        )
        table, _, _ = outcomes.build_table(spec, library, sim_params, chunk_size=128)
        assert table.valid.all()
        rates.append(table.success.mean())
        tables.append(np.asarray(table.success[..., 0]).reshape(-1, 3, 2))  # one seed
    assert abs(rates[0] - rates[1]) <= 0.05, rates
    per_pitch = [t.mean(axis=(0, 2)) for t in tables]  # VS, TV, TA
    np.testing.assert_allclose(per_pitch[0], per_pitch[1], atol=0.05)
    flipped = np.mean(tables[0] != tables[1])
    assert flipped <= 0.05, flipped


@pytest.mark.slow
def test_calibrate_smoke(tmp_path):
    state, out = tmp_path / "state.npz", tmp_path / "fit.json"
    cmd = [
        sys.executable,
        "scripts/calibrate.py",
        "--foods",
        "banana_ripe",
        "--generations",
        "1",
        "--population",
        "2",
        "--instances",
        "1",
        "--chunk",
        "36",
        "--state",
        str(state),
        "--out",
        str(out),
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=1200)
    assert state.exists() and out.exists()
    # resuming with the same total does no further work and keeps the state
    again = subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=600)
    assert "resumed" in again.stdout
    np.testing.assert_equal(np.load(state)["generation"], 1)
    # a state fitted under one model variant does not resume under another
    other = subprocess.run(
        cmd + ["--tip-resistance", "path"], capture_output=True, text=True, timeout=600
    )
    assert other.returncode != 0 and "--tip-resistance axial" in other.stderr


@pytest.mark.slow
def test_calibrate_candidates_share_instances_and_noise(library, sim_params):
    """Equal candidates get equal rates: the search ranks on common random numbers."""
    calibrate = load_module(REPO / "scripts/calibrate.py", "calibrate_script")
    foods = ["banana_ripe"]
    mean = np.log([[getattr(library[f], k) for k in calibrate.PARAMS] for f in foods])
    cands = np.repeat(mean[:, None], 2, axis=1)  # [F, P=2, D], two equal candidates
    args = types.SimpleNamespace(instances=2, seeds=1, chunk=36, mode="fork")

    runner = calibrate.shape_runner("fork", sim_params)
    rates = calibrate.evaluate(
        cands, foods, library, args, jax.random.key(5), runner
    )  # [F, P, 3, 6]
    np.testing.assert_array_equal(rates[:, 0], rates[:, 1])
