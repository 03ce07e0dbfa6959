"""Summary tables: the DESIGN schema, CIs, blank unused hyperparameters."""

import numpy as np
import pandas as pd

from mjx_bite.analysis.tables import (
    SUMMARY_COLUMNS,
    ci95,
    summarize_points,
    to_markdown,
)
from mjx_bite.run import Metrics

SCHEMA = [
    "algorithm",
    "alpha",
    "reg",
    "epsilon",
    "dim",
    "num_seeds",
    "horizon",
    "regret_mean",
    "regret_ci95",
    "final_success_mean",
]


def _metrics(num, linear=True):
    rng = np.random.default_rng(0)
    return Metrics(
        regret=np.cumsum(rng.random((num, 5)), axis=1),
        cum_loss=rng.random(num),
        optimal_frac=rng.random(num),
        final_success=rng.random(num),
        action_counts=np.ones((num, 6), np.int32),
        actions=None,
        losses=None,
        regret_trace=None,
        regret_linear=np.cumsum(rng.random((num, 5)), axis=1) if linear else None,
    )


def test_rows_follow_the_schema_and_statistics():
    m = _metrics(8)
    points = (
        {"alpha": 0.1, "reg": 1.0, "epsilon": None},
        {"alpha": 0.5, "reg": 1.0, "epsilon": None},
    )
    point = np.repeat([0, 1], 4).astype(np.int32)
    df, means, cis = summarize_points("linucb", 16, 100, points, point, m)
    assert list(df.columns[: len(SCHEMA)]) == SCHEMA
    assert list(df.columns) == SUMMARY_COLUMNS
    assert df.epsilon.isna().all()  # unused: blank in the CSV
    np.testing.assert_allclose(
        df.regret_mean, [m.regret[:4, -1].mean(), m.regret[4:, -1].mean()]
    )
    half = 1.96 * m.regret[:4, -1].std(ddof=1) / 2.0
    np.testing.assert_allclose(df.regret_ci95[0], half)
    np.testing.assert_allclose(df.regret_linear_mean[1], m.regret_linear[4:, -1].mean())
    assert means.shape == cis.shape == (2, 5)
    assert ",," in df.to_csv(index=False)  # blank epsilon


def test_without_a_linear_reference_the_column_is_blank():
    df, _, _ = summarize_points(
        "uniform", 16, 100, ({},), np.zeros(3, np.int32), _metrics(3, linear=False)
    )
    assert pd.isna(df.regret_linear_mean[0])
    assert "| uniform |" in to_markdown(df)


def test_ci95_of_one_seed_is_zero():
    assert float(ci95(np.ones((1,)))) == 0.0
