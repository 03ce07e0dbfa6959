"""report.md of `mjx-bite paper`: every stage's table and figure, and a reading.

Every sentence of the reading is computed from the stage tables it cites.
"""

from __future__ import annotations

import pathlib

import pandas as pd

from mjx_bite.analysis import fidelity
from mjx_bite.analysis.tables import SHORT_COLUMNS, row_label, to_markdown


def _table(path: pathlib.Path, columns: list[str] | None = None, rows: int = 12) -> str:
    if not path.exists():
        return f"({path.name} missing)\n"
    df = pd.read_csv(path)
    if columns:
        df = df[[c for c in columns if c in df.columns]]
    return to_markdown(df.head(rows))


def report(out_dir: pathlib.Path, stages: dict, timings: dict) -> str:
    """report.md: each stage's main table and figure, and a reading computed from them.

    Args:
      out_dir: the study folder (DIR/<stage>/ tables).
      stages: each stage's resolved config (the protocol's phases are read).
      timings: stage -> seconds (None: reused).
    """
    sweep = pd.read_csv(out_dir / "sweep" / "summary.csv")
    learners = sweep[~sweep.algorithm.isin(["uniform", "oracle"])]
    best = learners.nsmallest(1, "regret_mean").iloc[0]
    uniform = sweep[sweep.algorithm == "uniform"].regret_mean.mean()
    proto = pd.read_csv(out_dir / "protocol" / "protocol_summary.csv")
    lin = proto[proto.algorithm == "linucb"].iloc[0]
    beliefs_path = out_dir / "protocol" / "prior_beliefs.csv"
    # written only when the protocol ran with the warm start
    beliefs = pd.read_csv(beliefs_path) if beliefs_path.exists() else None
    lines = [
        "# mjx_bite study report",
        "",
        "Stage times (s): "
        + ", ".join(
            f"{k} {'reused' if v is None else f'{v:.0f}'}" for k, v in timings.items()
        ),
        "",
        *_fidelity_section(out_dir / "simulate" / "skewer_outcomes.csv"),
        *_section(
            "Featurizer: predicted success vs food-mean baseline",
            _table(out_dir / "featurize" / "metrics.csv"),
            "featurize/training_curves.png",
        ),
        "SPANet-baseline policy on each food:",
        "",
        _table(out_dir / "featurize" / "baseline.csv", rows=40),
        *_section(
            "Sweep on unseen foods (lowest regret first)",
            _table_sorted(out_dir / "sweep" / "summary.csv"),
            "sweep/regret_curves.png",
        ),
        *_section(
            "Robot protocol",
            _table(out_dir / "protocol" / "protocol_summary.csv"),
            "protocol/protocol_actions.png",
        ),
        *_beliefs_section(beliefs),
        *_frontier_section(out_dir / "protocol" / "protocol_frontier.csv"),
        *_section(
            "Off-policy estimators vs ground truth",
            _table(out_dir / "ope" / "ope_bias_variance.csv", rows=40),
            "ope/ope_bias_variance.png",
        ),
        "## Reading",
        "",
        (
            f"On the unseen foods the best learner setting was {row_label(best)} "
            f"with cumulative regret {best.regret_mean:.1f} +- "
            f"{best.regret_ci95:.1f} after {int(best.horizon)} rounds, against "
            f"{uniform:.1f} for uniform random choice. In the robot protocol LinUCB "
            f"(alpha {lin.alpha}) first tried TA on ripe banana after a median of "
            f"{lin.first_ta_median:.0f} attempts; {100 * lin.seeds_ta_last5_ge80:.0f}% "
            f"of seeds chose TA in at least 4 of the last 5 ripe-banana attempts, and "
            f"the best carrot action was chosen in "
            f"{100 * lin.carrot_optimal_rate:.0f}% of carrot attempts."
            + _frontier_reading(out_dir / "protocol" / "protocol_frontier.csv")
            + _ope_reading(out_dir / "ope" / "ope_bias_variance.csv")
            + _beliefs_reading(beliefs, _learning_attempts(stages))
        ),
        "",
    ]
    return "\n".join(lines)


def _section(title: str, table: str, figure: str) -> list[str]:
    """A report section: heading, markdown table, figure."""
    name = figure.split("/")[0]
    return [f"## {title}", "", table, f"![{name}]({figure})", ""]


def _beliefs_section(beliefs: pd.DataFrame | None) -> list[str]:
    if beliefs is None:
        return []
    return [
        "What the warm start predicted for each phase food before any attempt "
        "(`prior_rows`: the attempts the prior weighs as):",
        "",
        to_markdown(beliefs.head(24)),
    ]


def _learning_attempts(stages: dict) -> int:
    """Attempts of the protocol's learning phase (its second)."""
    return int(stages["protocol"].phases[1][1])


def _beliefs_reading(beliefs: pd.DataFrame | None, attempts: int) -> str:
    if beliefs is None:
        return ""
    ripe = beliefs[beliefs.food == "banana_ripe"].set_index("action")
    if not {"VS0", "TA0"} <= set(ripe.index):
        return ""
    vs, ta = ripe.loc["VS0"], ripe.loc["TA0"]
    lo, hi = ripe.prior_rows.min(), ripe.prior_rows.max()
    return (
        f" Before any attempt the warm start predicted ripe banana's VS0 at "
        f"{vs.prior_success:.2f} and TA0 at {ta.prior_success:.2f} (true "
        f"{vs.true_success:.2f} and {ta.true_success:.2f}), weighing as "
        f"{lo:.0f}-{hi:.0f} attempts per action, against the {attempts} "
        "ripe-banana attempts of the learning phase"
        + (": they move it little." if lo > attempts else ".")
    )


FRONTIER_SHOWN = [
    "form", "strength", "algorithm", "alpha", "epsilon", "gamma", "first_ta_median",
    "seeds_ta_last5_ge80", "ta_last5_ci95", "carrot_optimal_rate", "carrot_ci95",
    "meets_targets",
]  # fmt: skip


def _frontier_section(path: pathlib.Path) -> list[str]:
    """The frontier figure and its settings that meet the robot's figures."""
    if not path.exists():
        return []
    df = pd.read_csv(path)
    met = df[df.meets_targets]
    shown = met if len(met) else df.nlargest(8, "seeds_ta_last5_ge80")
    what = (
        f"{len(met)} of {len(df)} settings meet all three of the robot's figures"
        if len(met)
        else f"none of the {len(df)} settings meets all three; the 8 with most TA"
    )
    return [
        "## Protocol frontier: prior form x strength x learner",
        "",
        f"{what} (first TA by ripe attempt 10, TA in >= 4 of the last 5 for >= 70% "
        "of seeds, carrot optimal >= 80%):",
        "",
        to_markdown(shown[[c for c in FRONTIER_SHOWN if c in shown.columns]]),
        "![protocol](protocol/protocol_frontier.png)",
        "",
    ]


def _frontier_reading(path: pathlib.Path) -> str:
    """Which prior forms reach the targets, from protocol_frontier.csv."""
    if not path.exists():
        return ""
    df = pd.read_csv(path)
    met = df[df.meets_targets]
    if not len(met):
        return " No setting of the frontier met all three of the robot's figures."
    forms = ", ".join(
        f"{form} ({len(group)} of {int((df.form == form).sum())})"
        for form, group in met.groupby("form", sort=False)
    )
    return f" Settings of the frontier that met all three, by prior form: {forms}."


def _table_sorted(path: pathlib.Path) -> str:
    df = pd.read_csv(path).sort_values("regret_mean").head(15)
    return to_markdown(df[SHORT_COLUMNS])


def _ope_reading(path: pathlib.Path) -> str:
    """How the direct method's bias and the doubly robust sd change with n."""
    if not path.exists():
        return ""
    df = pd.read_csv(path)
    df = df[df.target == df.target.iloc[0]]
    sizes = sorted(df.n.unique())
    first, last = sizes[0], sizes[-1]

    def cell(estimator: str, n: int, column: str) -> float:
        row = df[(df.estimator == estimator) & (df.n == n)]
        return float(row[column].iloc[0])

    dm0, dm1 = abs(cell("dm", first, "bias")), abs(cell("dm", last, "bias"))
    dr0, dr1 = abs(cell("dr", first, "bias")), abs(cell("dr", last, "bias"))
    sd0, sd1 = cell("dr", first, "sd"), cell("dr", last, "sd")
    # "does not shrink": at the most data it keeps at least half its bias
    trend = "is still" if dm1 >= 0.5 * dm0 else "falls to"
    return (
        f" Off-policy estimates of the {df.target.iloc[0]}-level value: the direct "
        f"method's |bias| is {dm0:.3f} at n = {first} logged rows and {trend} "
        f"{dm1:.3f} at n = {last}; the doubly robust estimate's goes from "
        f"{dr0:.3f} to {dr1:.3f}, its sd from {sd0:.3f} to {sd1:.3f}."
    )


def _fidelity_section(sim_csv: pathlib.Path) -> list[str]:
    """Simulated vs real: MAE, best pitch, per background (analysis.fidelity)."""
    if not sim_csv.exists():
        return ["## Simulated vs real outcomes", "", f"({sim_csv.name} missing)", ""]
    res = fidelity.compare(pd.read_csv(sim_csv), pd.read_csv(fidelity.REAL))
    text = fidelity.markdown(res).splitlines()[1:]  # its title: ours below
    return [
        "## Simulated vs real outcomes",
        *("#" + line if line.startswith("## ") else line for line in text),
        "",
    ]
