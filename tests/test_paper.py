"""`mjx-bite paper`: config resolution and the checks made before any compute."""

from types import SimpleNamespace

import pandas as pd
import pytest

from mjx_bite.analysis import fidelity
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
    stages = {"protocol": SimpleNamespace(phases=(("a", 3), ("banana_ripe", 27)))}
    text = paper.report(tmp_path, stages, {"simulate": 1.0})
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
    text = paper.report(tmp_path, stages, {"simulate": 1.0})
    assert "VS0 at 0.70 and TA0 at 0.30" in text
    assert "weighing as 250-255 attempts" in text
    assert "against the 27 ripe-banana attempts of the learning phase: they" in text
    stages = {"protocol": SimpleNamespace(phases=(("a", 3), ("banana_ripe", 300)))}
    text = paper.report(tmp_path, stages, {"simulate": 1.0})
    assert "the 300 ripe-banana attempts of the learning phase." in text

    # the OPE sentence follows its table, and the sim-vs-real section is the
    # comparison with the real file
    ope = pd.DataFrame(
        dict(
            target="food", n=[10, 10, 1000, 1000], estimator=["dm", "dr"] * 2,
            bias=[0.2, 0.1, 0.19, 0.01], sd=[0.3, 0.5, 0.03, 0.05],
        )
    )  # fmt: skip
    (tmp_path / "ope").mkdir()
    ope.to_csv(tmp_path / "ope" / "ope_bias_variance.csv", index=False)
    (tmp_path / "simulate").mkdir()
    real = pd.read_csv(fidelity.REAL)
    real.to_csv(tmp_path / "simulate" / "skewer_outcomes.csv", index=False)
    text = paper.report(tmp_path, stages, {"simulate": 1.0})
    assert "|bias| is 0.200 at n = 10 logged rows and is still 0.190 at" in text
    assert "its sd from 0.500 to 0.050" in text
    assert "pooled MAE (food x action): **0.000**" in text
    assert "### MAE per background and pitch" in text
    ope.loc[2, "bias"] = 0.01
    ope.to_csv(tmp_path / "ope" / "ope_bias_variance.csv", index=False)
    assert "and falls to 0.010" in paper.report(tmp_path, stages, {"simulate": 1.0})
    assert "| banana_ripe | TA90 |" in text


def test_stage_json_records_compile_io_and_compute_seconds(tmp_path, monkeypatch):
    """Every stage.json holds seconds, compile, I/O and compute seconds (>= 0)
    beside its work; stages stand in with a small compile and a file write."""
    import json

    import jax
    import jax.numpy as jnp

    from mjx_bite.commands import featurize, protocol, simulate, sweep
    from mjx_bite.io import atomic_save_npz, load_npz

    def stage(cfg, out_dir, *args, **kwargs):
        jax.jit(lambda x: x * 2.0 + 1.0)(jnp.arange(3.0)).block_until_ready()
        atomic_save_npz(out_dir / "x.npz", x=jnp.arange(1000.0))
        load_npz(out_dir / "x.npz")

    for module in (simulate, featurize, sweep, protocol):
        monkeypatch.setattr(module, "run", stage)
    monkeypatch.setattr(paper, "_run_ope", lambda cfg, d, _: stage(cfg, d))
    monkeypatch.setattr(paper, "report", lambda *args: "")
    paper.run(_config(), tmp_path, tmp_path / "cache")
    for name in paper.STAGES:
        info = json.loads((tmp_path / name / "stage.json").read_text())
        for key in ("seconds", "compile_seconds", "io_seconds", "compute_seconds"):
            assert info[key] >= 0.0, (name, key, info)
        assert info["io_seconds"] > 0.0  # the stand-in wrote and read a file
        assert info["compile_seconds"] + info["io_seconds"] <= info["seconds"] + 1e-6
        assert "work" in info


def test_stage_profile_splits_the_seconds():
    prof = paper.stage_profile(10.0, 3.0, 2.0)
    assert prof == dict(
        seconds=10.0, compile_seconds=3.0, io_seconds=2.0, compute_seconds=5.0
    )
    assert paper.stage_profile(1.0, 0.8, 0.5)["compute_seconds"] == 0.0
