"""Summary tables: mean and 95% CI over seeds per grid point, plus baselines."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

SUMMARY_COLUMNS = [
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
    "final_success_ci95",
    "optimal_frac_mean",
    "cum_loss_mean",
    "regret_linear_mean",
    "regret_linear_ci95",
    "gamma",  # discount of dlinucb / degreedy (blank for the other learners)
]


# The columns a terminal or report shows of a summary table: the DESIGN schema's
# first ten, less the horizon (one value per table), with gamma after epsilon.
SHORT_COLUMNS = [c for c in SUMMARY_COLUMNS[:10] if c != "horizon"]
SHORT_COLUMNS.insert(SHORT_COLUMNS.index("epsilon") + 1, "gamma")


def ci95(values: np.ndarray, axis: int = 0) -> np.ndarray:
    """Half-width 1.96 * sd / sqrt(n) of the mean along `axis` (0 when n == 1)."""
    values = np.asarray(values, np.float64)
    n = values.shape[axis]
    if n < 2:
        return np.zeros(np.delete(values.shape, axis))
    return 1.96 * values.std(axis=axis, ddof=1) / np.sqrt(n)


def summarize_points(
    algorithm: str,
    dim: int,
    horizon: int,
    points: Sequence[dict],
    point: np.ndarray,
    metrics,
) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """One summary row per grid point.

    Args:
      algorithm: learner name (or "uniform"/"oracle").
      dim: feature width d.
      horizon: T.
      points: per grid point, {alpha, reg, epsilon, gamma} with None for unused.
      point: [L] grid-point index of each learner.
      metrics: Metrics with a leading [L] axis (numpy).

    Returns:
      (rows DataFrame, regret curve means [P, C], curve CI half-widths [P, C]).
    """
    rows, means, cis = [], [], []
    for p, values in enumerate(points):
        sel = point == p
        regret = np.asarray(metrics.regret)[sel]  # [S, C]
        final = np.asarray(metrics.final_success)[sel]
        linear = getattr(metrics, "regret_linear", None)
        linear = None if linear is None else np.asarray(linear)[sel][:, -1]
        rows.append(
            {
                "algorithm": algorithm,
                **{
                    k: (np.nan if values.get(k) is None else float(values[k]))
                    for k in ("alpha", "reg", "epsilon")
                },
                "gamma": np.nan
                if values.get("gamma") is None
                else float(values["gamma"]),
                "dim": int(dim),
                "num_seeds": int(sel.sum()),
                "horizon": int(horizon),
                "regret_mean": float(regret[:, -1].mean()),
                "regret_ci95": float(ci95(regret[:, -1])),
                "final_success_mean": float(final.mean()),
                "final_success_ci95": float(ci95(final)),
                "optimal_frac_mean": float(
                    np.asarray(metrics.optimal_frac)[sel].mean()
                ),
                "cum_loss_mean": float(np.asarray(metrics.cum_loss)[sel].mean()),
                "regret_linear_mean": np.nan
                if linear is None
                else float(linear.mean()),
                "regret_linear_ci95": np.nan if linear is None else float(ci95(linear)),
            }
        )
        means.append(regret.mean(axis=0))
        cis.append(ci95(regret))
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS), np.stack(means), np.stack(cis)


def to_markdown(df: pd.DataFrame, floatfmt: str = "{:.4g}") -> str:
    """A GitHub-flavoured markdown table (blank for NaN)."""

    def cell(v) -> str:
        if isinstance(v, float | np.floating):
            return "" if np.isnan(v) else floatfmt.format(v)
        return str(v)

    header = "| " + " | ".join(df.columns) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    body = [
        "| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(False)
    ]
    return "\n".join([header, rule, *body]) + "\n"


def row_label(row: pd.Series) -> str:
    """Short legend label of a summary row."""
    parts = [f"{row['algorithm']} d={row['dim']}"]
    names = (("alpha", "a"), ("reg", "lam"), ("epsilon", "eps"), ("gamma", "g"))
    for name, short in names:
        if name in row and not pd.isna(row[name]):
            parts.append(f"{short}={row[name]:g}")
    return " ".join(parts)
