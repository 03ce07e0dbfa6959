"""--distributed: the first process writes the outputs, the others nothing."""

import tempfile

import jax
import numpy as np
import pytest

from mjx_bite import cli, io
from mjx_bite.sharding import from_first_process

SWEEP = [
    "--config=sweeps/smoke.py",
    "--config.num_seeds=2",
    "--config.base.horizon=6",
    "--config.axes.alpha=(0.1,)",
    "--config.axes.epsilon=(0.1,)",
    "--config.axes.dim=(3,)",
]


@pytest.fixture
def as_process(monkeypatch):
    """Makes --distributed's initialize a no-op and sets this process's index."""

    def become(index: int) -> None:
        monkeypatch.setattr(jax.distributed, "initialize", lambda *a, **k: None)
        # the suite's compile cache stays where tests/conftest.py put it
        monkeypatch.setattr(io, "enable_compilation_cache", lambda *a, **k: None)
        monkeypatch.setattr(jax, "process_index", lambda *a, **k: index)

    return become


@pytest.mark.parametrize("index", [0, 1])
def test_only_the_first_process_writes_a_sweep(
    tmp_path, monkeypatch, as_process, index
):
    as_process(index)
    out, cache, scratch = tmp_path / "out", tmp_path / "cache", tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    argv = ["mjx-bite", "sweep", *SWEEP, "--out", str(out)]
    assert cli.main([*argv, "--cache-dir", str(cache), "--distributed"]) == 0
    if index == 0:
        assert (out / "summary.csv").stat().st_size > 0
        assert (out / "config.json").exists()
    else:
        assert not out.exists()
    assert not list(scratch.glob("mjx_bite*"))  # no scratch output folder either
    assert cache.exists()  # every process keeps its own caches


def test_protocol_without_an_output_folder_writes_nothing(tmp_path, monkeypatch):
    from mjx_bite.commands import protocol as command
    from tests.test_protocol import (
        NAMES,
        FakeContexts,
        FakeTable,
        small_config,
        small_table,
    )

    features, success, valid, food = small_table()
    table = FakeTable(success, valid, food, NAMES)
    ctx = FakeContexts(
        features, np.arange(12), food == 0, np.full(12, "isolated"), features[:, None]
    )
    monkeypatch.chdir(tmp_path)
    command.run(small_config(), None, None, table, ctx)
    assert list(tmp_path.iterdir()) == []


def test_from_first_process_keeps_values_on_one_process():
    flags = from_first_process([True, False, True])
    assert flags.dtype == bool and flags.tolist() == [True, False, True]
    np.testing.assert_array_equal(from_first_process(np.arange(3)), np.arange(3))


def test_paper_writes_only_with_an_output_folder(tmp_path, monkeypatch):
    """The stages run on every process; markers, OPE and the report only where
    there is an output folder, and a finished stage is reused."""
    from mjx_bite.commands import featurize, paper, protocol, simulate, sweep
    from mjx_bite.configs_loader import load_config_file

    ran = []

    def recorder(name):
        def run(config, out_dir, *args, **kwargs):
            ran.append((name, out_dir is None))

        return run

    for module in (simulate, featurize, sweep, protocol):
        monkeypatch.setattr(module, "run", recorder(module.__name__.split(".")[-1]))
    monkeypatch.setattr(paper, "_run_ope", lambda cfg, d, src: ran.append(("ope", d)))
    monkeypatch.setattr(paper, "report", lambda *a: "report")
    config = load_config_file("configs/paper.py")
    monkeypatch.chdir(tmp_path)
    paper.run(config, None, None)
    assert ran == [(n, True) for n in paper.STAGES[:-1]]  # no OPE
    assert list(tmp_path.iterdir()) == []
    ran.clear()
    out = tmp_path / "out"
    paper.run(config, out, None)
    assert [n for n, _ in ran] == list(paper.STAGES)
    assert (out / "report.md").read_text() == "report"
    assert all((out / n / "stage.json").exists() for n in paper.STAGES)
    ran.clear()
    paper.run(config, out, None)
    assert ran == []  # every stage finished earlier
