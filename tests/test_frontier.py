"""Protocol frontier: settings, metrics with CIs, targets, and a run on a table."""

import numpy as np
import pandas as pd
import pytest

from mjx_bite import frontier, protocol, specs
from mjx_bite.configs_loader import load_config_file
from mjx_bite.envs.table import warm_start_prior
from mjx_bite.protocol import Learner

from .test_protocol import NAMES, small_table

LEARNERS = (Learner("linucb", alpha=0.05), Learner("egreedy", epsilon=0.1))


def test_expand_forms_strengths_and_learners():
    setup = frontier.FrontierSetup(("weighted", "none"), (1.0, 30.0), LEARNERS, 4)
    weighted = frontier.expand(setup, "weighted")
    assert [(lr.algorithm, lr.strength) for lr in weighted] == [
        ("linucb", 1.0), ("linucb", 30.0), ("egreedy", 1.0), ("egreedy", 30.0),
    ]  # fmt: skip
    assert [lr.strength for lr in frontier.expand(setup, "none")] == [np.inf] * 2


def test_rows_known_answers_and_targets():
    phases = [("a", 2), ("b", 6), ("c", 2), ("d", 2)]
    actions = np.zeros((1, 4, 12), np.int32)
    actions[0, :2, 2:8] = [0, 4, 4, 4, 5, 4]  # first TA at 2, 5 of the last 5
    optimal = np.zeros((1, 4, 12), bool)
    optimal[0, :, 8:10] = [[True, True], [True, False], [True, True], [True, True]]
    record = protocol.ProtocolRecord(actions, optimal, np.zeros((1, 4, 12)))
    (row,) = frontier.setting_rows(
        record, (LEARNERS[0]._replace(strength=10.0),), "published", 100.0, 4, phases
    )
    assert row["seeds_ta_last5_ge80"] == 0.5
    assert row["ta_last5_ci95"] == pytest.approx(1.96 * np.sqrt(0.25 / 4))
    assert row["carrot_optimal_rate"] == 7 / 8
    per_seed = np.array([1.0, 0.5, 1.0, 1.0])
    assert row["carrot_ci95"] == pytest.approx(1.96 * per_seed.std(ddof=1) / 2)
    assert row["first_ta_median"] == 4.5  # 2, 2, never (7), never (7)
    assert row["strength"] == 10.0 and row["epsilon"] is None
    assert not row["meets_targets"]  # half the seeds adopt TA
    good = dict(row, seeds_ta_last5_ge80=0.9, first_ta_median=3.0)
    assert frontier.meets_targets(good)
    assert not frontier.meets_targets(dict(good, carrot_optimal_rate=0.79))


def test_run_frontier_matches_the_protocol_per_form(key):
    """The weighted form at strength inf is the protocol's own run (same seeds,
    same prior); "none" is the cold start; forms are run in the order given."""
    features, success, valid, food = small_table()
    params = protocol.protocol_params(features, success, valid, food, NAMES)
    seen = food == 0
    setup = frontier.FrontierSetup(
        ("weighted", "none"), (2.0, float("inf")), LEARNERS, num_seeds=5
    )
    rows = pd.DataFrame(
        frontier.run_frontier(
            setup, params, seen, food, key, dim=4, reg=1.0, phases=protocol.PHASES
        )
    )
    assert list(rows.form) == ["weighted"] * 4 + ["none"] * 2
    prior = warm_start_prior(key, params, seen, form="weighted", food=food)
    for form, p in (("weighted", prior), ("none", None)):
        record = protocol.run_protocol(params, 4, LEARNERS, 1.0, 5, prior=p)
        want = protocol.summary_rows(record, LEARNERS, 1.0, 4, protocol.PHASES)
        got = rows[rows.form == form]
        got = got[np.isinf(got.strength.fillna(np.inf))]  # "none": no strength
        for w, (_, g) in zip(want, got.iterrows(), strict=True):
            assert g.seeds_ta_last5_ge80 == w["seeds_ta_last5_ge80"]
            assert g.carrot_optimal_rate == w["carrot_optimal_rate"]
            assert g.first_ta_median == w["first_ta_median"]
    weak = rows[(rows.form == "weighted") & (rows.strength == 2.0)]
    assert len(weak) == 2


def test_bad_frontier_config_is_named():
    cfg = load_config_file("configs/protocol.py")
    cfg.frontier.forms = ("flat",)
    with pytest.raises(ValueError, match="frontier.forms"):
        specs.protocol_spec(cfg)
    cfg.frontier.forms = ("weighted",)
    cfg.frontier.strengths = (0.0,)
    with pytest.raises(ValueError, match="strength"):
        specs.protocol_spec(cfg)
    cfg.frontier.strengths = (1.0,)
    cfg.prior.form = "wrong"
    with pytest.raises(ValueError, match="prior.form"):
        specs.protocol_spec(cfg)
    cfg.prior.form = "none"
    cfg.frontier.forms = ()
    assert specs.protocol_spec(cfg).frontier is None
