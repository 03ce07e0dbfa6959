"""Robot protocol: metrics on fixed action sequences, runs on a hand-made table."""

from typing import NamedTuple

import numpy as np
import pandas as pd
import pytest

from mjx_bite import protocol, specs
from mjx_bite.analysis.plots import plot_action_counts
from mjx_bite.commands import protocol as command
from mjx_bite.configs_loader import load_config_file
from mjx_bite.constants import ACTION_NAMES
from mjx_bite.envs.table import warm_start_prior
from mjx_bite.protocol import Learner
from tests.conftest import assert_figure

NAMES = ("apple", "banana_unripe", "banana_ripe", "carrot")


def small_table(num_per_food=3, num_seeds=4):
    """Deterministic outcomes: ripe banana only TA works, carrot only VS90, unripe
    banana VS0 and TA0 half the time, apple (seen) only TV0."""
    rng = np.random.default_rng(0)
    food = np.repeat(np.arange(4), num_per_food)
    n = food.size
    success = np.zeros((n, 6, num_seeds), bool)
    success[food == 0, 2] = True
    success[food == 1, 0, : num_seeds // 2] = True
    success[food == 1, 4, : num_seeds // 2] = True
    success[food == 2, 4] = True
    success[food == 2, 5] = True
    success[food == 3, 1] = True
    valid = np.ones_like(success)
    features = np.eye(4, dtype=np.float32)[food] + 0.05 * rng.normal(size=(n, 4))
    return features.astype(np.float32), success, valid, food


def test_metrics_on_fixed_action_sequences():
    phases = [("a", 2), ("b", 6), ("c", 2), ("d", 2)]
    actions = np.zeros((2, 12), np.int32)
    actions[0, 2:8] = [0, 0, 4, 4, 5, 4]  # first TA at attempt 3; 4/5 TA at 6
    actions[1, 2:8] = [0, 1, 2, 3, 0, 1]  # never TA
    optimal = np.zeros((2, 12), bool)
    optimal[0, 8:12] = [True, True, True, False]
    optimal[1, 8:12] = [False, True, False, False]
    m = protocol.protocol_metrics(actions, optimal, phases)
    assert m["first_ta_median"] == 5.0  # median of 3 and 7 (never: 6 + 1)
    assert m["first_ta_mean"] == 5.0
    assert m["ta_adopted_median"] == 6.5  # median of 6 and 7 (never)
    assert m["seeds_ta_adopted"] == 0.5
    assert m["seeds_ta_last5_ge80"] == 0.5  # seed 0: 0,4,4,5,4
    assert m["carrot_optimal_rate"] == 0.75
    assert m["ripe_final_optimal_rate"] == 0.25
    # Only 3 TA in the last 5 -> not adopted at the end.
    actions[0, 2:8] = [4, 4, 4, 4, 0, 0]
    m = protocol.protocol_metrics(actions, optimal, phases)
    assert m["first_ta_median"] == 4.0  # median of 1 and 7
    assert m["ta_adopted_median"] == 6.0  # seed 0 adopted at 5, seed 1 never (7)
    assert m["seeds_ta_last5_ge80"] == 0.0


def test_bad_inputs():
    features, success, valid, food = small_table()
    with pytest.raises(ValueError, match="unknown food.*durian"):
        protocol.protocol_params(
            features, success, valid, food, NAMES,
            [("banana_unripe", 5), ("durian", 5), ("carrot", 2), ("banana_ripe", 2)],
        )  # fmt: skip
    with pytest.raises(ValueError, match="4 phases"):
        protocol.protocol_params(features, success, valid, food, NAMES, [("carrot", 5)])
    with pytest.raises(ValueError, match=r"\[S, 12\]"):
        protocol.protocol_metrics(
            np.zeros((2, 11)),
            np.zeros((2, 11)),
            [("a", 2), ("b", 6), ("c", 2), ("d", 2)],
        )
    params = protocol.protocol_params(features, success, valid, food, NAMES)
    with pytest.raises(ValueError, match="unknown algorithm"):
        protocol.run_protocol(params, 4, [Learner("ucb2")], 100.0, 2)
    with pytest.raises(ValueError, match="epsilon"):
        protocol.run_protocol(params, 4, [Learner("egreedy", epsilon=2.0)], 100.0, 2)


def test_protocol_runs_and_metrics_follow_the_table(tmp_path, key):
    features, success, valid, food = small_table()
    params = protocol.protocol_params(features, success, valid, food, NAMES)
    prior = warm_start_prior(key, params, food == 0, rows_per_instance=4)
    learners = protocol.LEARNERS
    record = protocol.run_protocol(params, 4, learners, 1.0, 6, prior=prior)
    assert record.actions.shape == (3, 6, 64) and record.optimal.shape == (3, 6, 64)
    # Ripe banana: optimal iff TA; carrot: optimal iff VS90 (the table's only success).
    ripe = np.r_[27:54, 59:64]
    np.testing.assert_array_equal(
        record.optimal[:, :, ripe], np.isin(record.actions[:, :, ripe], (4, 5))
    )
    np.testing.assert_array_equal(
        record.optimal[:, :, 54:59], record.actions[:, :, 54:59] == 1
    )
    np.testing.assert_array_equal(
        record.losses[:, :, ripe], ~record.optimal[:, :, ripe]
    )
    # Seeds are keyed by index: the first 3 of 6 equal a 3-seed run.
    fewer = protocol.run_protocol(params, 4, learners, 1.0, 3, prior=prior)
    np.testing.assert_array_equal(fewer.actions, record.actions[:, :3])
    rows = protocol.summary_rows(record, learners, 1.0, 4, protocol.PHASES)
    assert [r["algorithm"] for r in rows] == ["linucb", "egreedy", "egreedy"]
    assert list(rows[0]) == list(protocol.SUMMARY_COLUMNS)
    assert rows[0]["epsilon"] is None and rows[1]["alpha"] is None
    assert rows[0]["ripe_final_optimal_rate"] >= 0.8  # LinUCB adopts TA
    assert rows[0]["first_ta_median"] <= 10
    png = tmp_path / "counts.png"
    labels = [protocol.learner_label(lr) for lr in learners]
    plot_action_counts(png, record.actions, labels, protocol.PHASES)
    assert_figure(png, width=3 * 504, height=432)  # 3 panels of 4.2 x 3.6 in, dpi 120


def test_warm_start_prior_needs_seen_instances(key):
    features, success, valid, food = small_table()
    params = protocol.protocol_params(features, success, valid, food, NAMES)
    with pytest.raises(ValueError, match="seen"):
        warm_start_prior(key, params, np.zeros(12, bool))


def test_prior_beliefs_match_a_direct_ridge_fit():
    from mjx_bite import bandits

    features, success, valid, food = small_table()
    params = protocol.protocol_params(features, success, valid, food, NAMES)
    # logged rows on apple (the seen food): every action twice, outcome of seed 0
    rows_x = np.repeat(features[food == 0], 12, axis=0)
    rows_a = np.tile(np.arange(6), 2 * int((food == 0).sum()))
    rows_inst = np.repeat(np.flatnonzero(food == 0), 12)
    rows_loss = 1.0 - success[rows_inst, rows_a, 0]
    prop = np.full(rows_a.size, 0.25)  # weight 4 per row
    prior = bandits.prior_from_data(rows_x, rows_a, rows_loss, prop, num_arms=6)
    reg = 2.0
    rows = protocol.prior_beliefs(
        prior, params, reg, food, NAMES, ["banana_ripe", "apple"]
    )
    assert [r["food"] for r in rows] == ["banana_ripe"] * 6 + ["apple"] * 6
    x1 = np.concatenate([np.ones((12, 1)), features.astype(np.float64)], axis=1)
    logged = np.concatenate([np.ones((rows_a.size, 1)), rows_x], axis=1)
    for a in range(6):
        # weighted ridge as one least-squares problem: rows sqrt(w) x, sqrt(reg) I
        mine = rows_a == a
        design = np.concatenate([2.0 * logged[mine], np.sqrt(reg) * np.eye(5)])
        target = np.concatenate([2.0 * rows_loss[mine], np.zeros(5)])
        theta = np.linalg.lstsq(design, target, rcond=None)[0]
        a_inv = np.linalg.inv(design.T @ design)
        for j, f in ((a, 2), (6 + a, 0)):
            x = x1[food == f]
            r = rows[j]
            assert r["action"] == ACTION_NAMES[a]
            pred = (1 - x @ theta).mean()
            np.testing.assert_allclose(r["prior_success"], pred, atol=1e-5)
            quad = np.einsum("ni,ij,nj->n", x, a_inv, x)
            np.testing.assert_allclose(r["ucb_width"], np.sqrt(quad).mean(), rtol=1e-4)
            np.testing.assert_allclose(r["prior_rows"], (1 / quad).mean(), rtol=1e-4)
            truth = success[food == f, a].mean()
            np.testing.assert_allclose(r["true_success"], truth, atol=1e-6)
    # ripe banana: only TA works in the table; apple: only TV0, which the prior saw
    assert [rows[j]["true_success"] for j in range(6)] == [0, 0, 0, 0, 1, 1]
    assert rows[6 + 2]["prior_success"] > 0.9
    assert rows[6 + 2]["prior_rows"] > 10 * rows[2]["prior_rows"]


class FakeTable(NamedTuple):
    """The OutcomeTable fields the protocol reads."""

    success: np.ndarray
    valid: np.ndarray
    food: np.ndarray
    food_names: tuple


class FakeContexts(NamedTuple):
    """The ContextTable fields the protocol reads."""

    features: np.ndarray
    instance: np.ndarray
    seen: np.ndarray
    background: np.ndarray
    views: np.ndarray


def small_config(dim=4):
    cfg = load_config_file("configs/protocol.py")
    cfg.unlock()
    cfg.dim, cfg.num_seeds = dim, 3
    cfg.featurizer.dims = (4, 8)
    cfg.frontier.num_seeds, cfg.frontier.strengths = 3, (2.0, float("inf"))
    return cfg


def test_config_loads_with_nested_sim_and_featurizer():
    cfg = load_config_file("configs/protocol.py")
    assert cfg.reg == 100.0 and cfg.dim == 128 and cfg.num_seeds == 1000
    assert "num_instances" in cfg.sim and "dims" in cfg.featurizer
    assert "sim" not in cfg.featurizer
    s = specs.protocol_spec(cfg)
    assert s.phases == protocol.PHASES
    # the published learners, each with the config's prior strength
    strength = cfg.prior.strength
    assert s.learners == tuple(
        lr._replace(strength=strength) for lr in protocol.LEARNERS
    )
    assert (s.prior_form, s.sampling) == ("weighted", "pass")


def test_command_writes_summary_and_plot(tmp_path):
    features, success, valid, food = small_table()
    table = FakeTable(success, valid, food, NAMES)
    order = np.arange(12)[::-1]  # contexts in another row order than the table
    ctx = FakeContexts(
        features[order],
        order,
        (food == 0)[order],
        np.full(12, "isolated"),
        features[order][:, None],
    )
    command.run(small_config(), tmp_path, tmp_path / "cache", table, ctx)
    summary = pd.read_csv(tmp_path / "protocol_summary.csv")
    assert list(summary.columns) == list(protocol.SUMMARY_COLUMNS)
    assert len(summary) == 3 and (summary.num_seeds == 3).all()
    for name in ("protocol_actions.png", "config.json", "provenance.json"):
        assert (tmp_path / name).stat().st_size > 0
    beliefs = pd.read_csv(tmp_path / "prior_beliefs.csv")  # warm start is on
    assert list(beliefs.columns) == list(protocol.BELIEF_COLUMNS)
    assert len(beliefs) == 3 * 6  # unripe, ripe (twice in the phases), carrot
    with np.load(tmp_path / "protocol_actions.npz") as f:
        assert f["actions"].shape == (3, 3, 64)
    front = pd.read_csv(tmp_path / "protocol_frontier.csv")
    assert list(front.form.unique()) == ["published", "weighted", "marginal", "none"]
    assert len(front) == 6 * 2 * 3 + 6  # learners x strengths per form; none: one
    assert_figure(tmp_path / "protocol_frontier.png", 840, 600)


def test_command_rejects_bad_config_before_compute(tmp_path):
    with pytest.raises(ValueError, match="dim=5 is not a featurizer width"):
        specs.protocol_spec(small_config(dim=5))
    features, success, valid, food = small_table()
    table = FakeTable(success, valid, food, ("apple", "durian", "kiwi", "carrot"))
    with pytest.raises(ValueError, match="lacks"):
        command.run(small_config(), tmp_path, None, table)
