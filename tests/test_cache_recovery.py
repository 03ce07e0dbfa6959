"""Corrupt cache entries are reported, set aside and recomputed (same results)."""

import logging

import jax
import numpy as np
import pytest

from mjx_bite import bandits, outcomes
from mjx_bite.envs.synthetic import make_synthetic
from mjx_bite.io import verified
from mjx_bite.perception import pipeline
from mjx_bite.sweep import build_grid, run_grid
from tests.perception.conftest import tiny_spec, tiny_table  # noqa: F401
from tests.test_outcomes import fake, library, params, spec  # noqa: F401


def truncate(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def flip_bit(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))


SPOIL = {"truncated": truncate, "bit-flipped": flip_bit}


def only(paths):
    assert len(paths) == 1, paths
    return paths[0]


@pytest.mark.parametrize("spoil", sorted(SPOIL))
def test_outcome_table(spoil, fake, spec, library, params, tmp_path, caplog):  # noqa: F811
    cold, key, hit = outcomes.build_table(spec, library, params, 16, tmp_path)
    entry = only(list(tmp_path.glob("outcomes/table_*.npz")))
    SPOIL[spoil](entry)
    with caplog.at_level(logging.WARNING):
        again, key2, hit2 = outcomes.build_table(spec, library, params, 16, tmp_path)
    assert "corrupt cache entry" in caplog.text and not hit2 and key2 == key
    assert entry.with_name(entry.name + ".corrupt").exists()
    for a, b in zip(cold[:-1], again[:-1]):
        np.testing.assert_array_equal(a, b)
    assert outcomes.build_table(spec, library, params, 16, tmp_path)[2]  # healed


def test_entry_without_its_checksum_is_not_trusted(tmp_path):
    path = tmp_path / "entry.npz"
    np.savez(path, x=np.arange(3))
    assert not verified(path)  # written, but its checksum never was: recomputed
    assert not (tmp_path / "entry.npz.corrupt").exists()  # an old entry, not corrupt


@pytest.mark.parametrize("spoil", sorted(SPOIL))
def test_contexts(spoil, tiny_table, tmp_path, caplog):  # noqa: F811
    feat = tiny_spec()
    cold = pipeline.featurize(tiny_table, feat, tmp_path)
    entry = sorted(tmp_path.glob("perception/contexts_*/contexts_d4.npz"))[0]
    SPOIL[spoil](entry)
    with caplog.at_level(logging.WARNING):
        again = pipeline.featurize(tiny_table, feat, tmp_path)
    assert "corrupt cache entry" in caplog.text and not again.hits["contexts"]
    assert again.hits["renders"]  # the other layers were sound and reused
    for d in feat.dims:
        np.testing.assert_array_equal(
            again.contexts[d].features, cold.contexts[d].features
        )


@pytest.mark.parametrize("spoil", sorted(SPOIL))
def test_sweep_chunk(spoil, tmp_path, caplog):
    env, env_params = make_synthetic(jax.random.key(3), 8, pool_size=64)
    bandit = bandits.make_for_runner("linucb", 6, 8)
    grid = build_grid("linucb", {"alpha": (0.1, 1.0)}, 4, bandits.Hyper(reg=1.0))

    def run():
        return run_grid(
            bandit, env, env_params, grid, 40, checkpoints=(20, 40), chunk_size=4,
            resume_dir=tmp_path, progress=False,
        )  # fmt: skip

    cold = run()
    chunks = sorted(tmp_path.glob("*_chunk*.npz"))
    assert len(chunks) == 2
    SPOIL[spoil](chunks[1])
    with caplog.at_level(logging.WARNING):
        again = run()
    assert "corrupt cache entry" in caplog.text
    for a, b in zip(cold, again):
        if a is not None:
            np.testing.assert_array_equal(a, b)
