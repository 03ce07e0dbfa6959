"""Simulated vs real skewering success: the fidelity numbers of an outcome table.

Compares a simulated skewer_outcomes.csv with the real robot file, per food x
action pooled over backgrounds and per background: mean absolute error (also
per pitch and per background x pitch), best-pitch agreement on the 16 SPANet
foods (a pitch's success is that of its better roll; right when the real
success of the simulated best pitch is within 0.09 of the real best), banana TA
by background, and the paper's banana figures. Used by scripts/sim_report.py
and the study report (`mjx-bite paper`).
"""

from __future__ import annotations

import pathlib

import numpy as np
import pandas as pd

from mjx_bite.constants import ACTION_NAMES, PITCHES, REAL_OUTCOMES, paper_figures

REAL = REAL_OUTCOMES
PAPER = paper_figures()

KEYS = ["food", "background", "pitch", "roll_deg"]
SPANET = (
    "apple",
    "banana",
    "bell_pepper",
    "broccoli",
    "cantaloupe",
    "carrot",
    "cauliflower",
    "celery",
    "cherry_tomato",
    "grape",
    "honeydew",
    "kale",
    "kiwi",
    "lettuce",
    "spinach",
    "strawberry",
)


def _rates(df: pd.DataFrame, by: list[str]) -> pd.Series:
    g = df.groupby(by)[["successes", "trials"]].sum()
    return g.successes / g.trials.where(g.trials > 0)


def compare(sim: pd.DataFrame, real: pd.DataFrame) -> dict:
    """Acceptance numbers of a simulated table against the real one."""
    joined = real.merge(sim, on=KEYS, suffixes=("_real", "_sim"))
    res, errors = {}, {}
    for name, by in (
        ("pooled", ["food", "pitch", "roll_deg"]),
        ("per_background", KEYS),
    ):
        r = _rates(real, by)
        s = _rates(sim[sim.food.isin(real.food)], by)
        both = pd.concat([r.rename("real"), s.rename("sim")], axis=1).dropna()
        res[name] = both
        errors[name] = (both.real - both.sim).abs()
        res[f"mae_{name}"] = float(errors[name].mean())
    # where the error sits: mean |sim - real| per pitch (pooled over
    # backgrounds) and per background x pitch, over the same cells, in
    # PITCHES order
    by_pitch = errors["pooled"].groupby(level="pitch").mean()
    res["mae_by_pitch"] = {p: by_pitch[p] for p in PITCHES if p in by_pitch}
    by_bg = errors["per_background"].groupby(level=["background", "pitch"]).mean()
    by_bg = by_bg.unstack("pitch")
    res["mae_by_background_pitch"] = by_bg[[p for p in PITCHES if p in by_bg]]
    pooled = res["pooled"].reset_index()
    pitch = pooled.groupby(["food", "pitch"])[["real", "sim"]].max()
    mean_sim = pooled.groupby(["food", "pitch"]).sim.mean()
    pitch = pitch.assign(sim_mean=mean_sim).reset_index()
    right = {}
    for food in SPANET:
        p = pitch[pitch.food == food].set_index("pitch")
        if p.empty:
            continue
        # ties between pitches broken by the mean over both rolls
        best_sim = p.sort_values(["sim", "sim_mean"], ascending=False).index[0]
        right[food] = bool(p.real.max() - p.real[best_sim] <= 0.09)
    res["best_pitch_right"] = right
    bg = _rates(sim, ["food", "background", "pitch"])
    res["banana_ta"] = {
        b: float(bg.get(("banana", b, "TA"), np.nan))
        for b in ("isolated", "wall", "lettuce")
    }
    iso = sim[(sim.background == "isolated") & (sim.roll_deg == 0)]
    res["paper"] = {
        f: {
            p: float(_rates(iso[iso.food == f], ["pitch"]).get(p, np.nan))
            for p in PITCHES
        }
        for f in PAPER
    }
    res["joined"] = joined
    return res


def markdown(res: dict) -> str:
    """The report text."""
    lines = ["# Simulated vs real skewering success", ""]
    n_right = sum(res["best_pitch_right"].values())
    n_all = len(res["best_pitch_right"])
    wrong = [f for f, ok in res["best_pitch_right"].items() if not ok]
    lines += [
        f"- pooled MAE (food x action): **{res['mae_pooled']:.3f}** (target <= 0.10)",
        f"- per-background MAE: **{res['mae_per_background']:.3f}**",
        f"- best pitch right: **{n_right} / {n_all}** (target >= 14); wrong: {wrong}",
        f"- banana TA by background (sim): {res['banana_ta']} (wall > isolated?)",
        "- pooled MAE by pitch: "
        + ", ".join(f"{p} {v:.3f}" for p, v in res["mae_by_pitch"].items()),
    ]
    for f, target in PAPER.items():
        got = res["paper"][f]
        lines.append(
            f"- {f}: sim VS/TV/TA {got['VS']:.2f}/{got['TV']:.2f}/"
            f"{got['TA']:.2f} vs paper {target}"
        )
    by_bg = res["mae_by_background_pitch"]
    lines += ["", "## MAE per background and pitch", ""]
    lines.append("| background | " + " | ".join(by_bg.columns) + " |")
    lines.append("|---" * (len(by_bg.columns) + 1) + "|")
    for bg, row in by_bg.iterrows():
        lines.append(f"| {bg} | " + " | ".join(f"{v:.3f}" for v in row) + " |")
    lines += ["", "## Pooled over backgrounds (real / sim)", ""]
    tab = res["pooled"].reset_index()
    tab["action"] = tab.pitch + tab.roll_deg.astype(str)
    wide = tab.pivot_table(index="food", columns="action", values=["real", "sim"])
    cols = [c for c in ACTION_NAMES if ("real", c) in wide.columns]
    lines.append("| food | " + " | ".join(cols) + " |")
    lines.append("|---" * (len(cols) + 1) + "|")
    for food, row in wide.iterrows():
        cells = [
            f"{row[('real', c)]:.2f} / {row[('sim', c)]:.2f}"
            if not np.isnan(row[("real", c)])
            else "-"
            for c in cols
        ]
        lines.append(f"| {food} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot(res: dict, path: pathlib.Path) -> None:
    """Scatter of real vs simulated success, pooled and per background."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 4.2))
    for ax, name in zip(axes, ("pooled", "per_background")):
        d = res[name]
        ax.scatter(d.real, d.sim, s=12, alpha=0.6)
        ax.plot([0, 1], [0, 1], "k--", lw=1)
        ax.set(
            xlabel="real success",
            ylabel="simulated success",
            xlim=(-0.05, 1.05),
            ylim=(-0.05, 1.05),
            title=f"{name.replace('_', ' ')}: MAE {res['mae_' + name]:.3f}",
        )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
