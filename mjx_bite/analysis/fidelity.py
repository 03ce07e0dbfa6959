"""Simulated vs real skewering success: the fidelity numbers of an outcome table.

Compares a simulated skewer_outcomes.csv with the real robot file, per food x
action pooled over backgrounds and per background: mean absolute error (also
per pitch and per background x pitch), best-pitch agreement on the 16 SPANet
foods (a pitch's success is that of its better roll; right when the real
success of the simulated best pitch is within 0.09 of the real best), banana TA
by background, the paper's banana figures, mean success per background and TA
on isolated items (sim and robot). Beside these: the comparison of two model
variants on the same instances and noise keys (comparison_table) and the
median peak wrist-sensor force of VS against the robot's per-food list
(peak_forces, force_table). Used by scripts/sim_report.py and the study report
(`mjx-bite paper`).
"""

from __future__ import annotations

import pathlib

import numpy as np
import pandas as pd

from mjx_bite.constants import (
    ACTION_NAMES,
    BACKGROUNDS,
    FORCE_BAND,
    PITCHES,
    REAL_OUTCOMES,
    ROBOT_FORCE,
    paper_figures,
)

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
    # mean success per background and TA on isolated items, over the cells the
    # robot file has (sim and robot side by side)
    cells = res["per_background"].reset_index()
    res["background_mean"] = cells.groupby("background")[["real", "sim"]].mean()
    ta = cells[(cells.pitch == "TA") & (cells.background == "isolated")]
    res["ta_isolated"] = {"real": float(ta.real.mean()), "sim": float(ta.sim.mean())}
    res["joined"] = joined
    return res


FORCE_MEASURES = {
    "cut": "the tines' cutting resistance (peak_axial_force: what skewering "
    "takes, the sensor's reading without the support's push)",
    "sensor": "the wrist sensor's force norm (with the support's push: under "
    "the until-touch controller, the trip threshold wherever the tips reach "
    "the plate)",
}


def peak_forces(table, measure: str = "sensor") -> pd.DataFrame:
    """Median peak force (N) per food x action, isolated items.

    Args:
      table: an outcome_table.OutcomeTable; its haptic trace [N, 6, S, 64, 6]
        holds the wrist sensor's force (first 3) as sample means.
      measure: "sensor" (peak norm of the haptic force) or "cut" (the tines'
        peak axial cutting force, peak_axial_force [N, 6, S]); FORCE_MEASURES.

    Returns:
      DataFrame [foods with isolated rows, ACTION_NAMES]: the median over
      instances and seeds of each attempt's peak force.
    """
    if measure not in FORCE_MEASURES:
        raise ValueError(
            f"force measure {measure!r}: choose from {list(FORCE_MEASURES)}"
        )
    if measure == "cut":
        peak = table.peak_axial_force  # [N, 6, S]
    else:
        peak = np.linalg.norm(table.haptic[..., :3], axis=-1).max(axis=-1)
    iso = table.background == BACKGROUNDS.index("isolated")
    out = {}
    for f, name in enumerate(table.food_names):
        rows = iso & (table.food == f)
        if rows.any():
            out[name] = np.median(peak[rows], axis=(0, 2))  # [6]
    return pd.DataFrame(out, index=list(ACTION_NAMES)).T


def trip_shares(table) -> pd.DataFrame | None:
    """Share of valid attempts whose insertion ended on a trip, food x action.

    Args:
      table: an OutcomeTable; its `tripped` [N, 6, S] (None in a table saved
        before the field existed, and the result is None).

    Returns:
      DataFrame [foods, ACTION_NAMES] pooled over backgrounds and seeds, with
      the isolated items' share of each food in column "isolated, all actions".
    """
    if table.tripped is None:
        return None
    hit = table.tripped & table.valid
    iso = table.background == BACKGROUNDS.index("isolated")
    out = {}
    for f, name in enumerate(table.food_names):
        rows = table.food == f
        if not rows.any():
            continue
        share = hit[rows].sum((0, 2)) / np.maximum(table.valid[rows].sum((0, 2)), 1)
        sel = rows & iso
        iso_share = hit[sel].sum() / max(int(table.valid[sel].sum()), 1)
        out[name] = list(share) + [iso_share]
    return pd.DataFrame(out, index=[*ACTION_NAMES, "isolated, all actions"]).T


def comparison_table(base: dict, new: dict, names=("baseline", "new")) -> str:
    """Two compare() results (same instances and noise keys) side by side.

    The acceptance numbers of each and their change, then the MAE per
    background x pitch of both.
    """
    lines = [
        f"| number | {names[0]} | {names[1]} | change |",
        "|---|---|---|---|",
    ]

    def row(label, a, b, fmt=".3f"):
        lines.append(f"| {label} | {a:{fmt}} | {b:{fmt}} | {b - a:+{fmt}} |")

    row("pooled MAE", base["mae_pooled"], new["mae_pooled"])
    row("per-background MAE", base["mae_per_background"], new["mae_per_background"])
    for p in PITCHES:
        row(f"MAE {p}", base["mae_by_pitch"][p], new["mae_by_pitch"][p])
    for bg in base["background_mean"].index:
        a, b = base["background_mean"].loc[bg], new["background_mean"].loc[bg]
        row(f"mean success {bg} (robot {a.real:.2f})", a.sim, b.sim)
    row(
        f"TA isolated (robot {base['ta_isolated']['real']:.2f})",
        base["ta_isolated"]["sim"],
        new["ta_isolated"]["sim"],
    )
    row(
        "best pitch right",
        sum(base["best_pitch_right"].values()),
        sum(new["best_pitch_right"].values()),
        "d",
    )
    a, b = base["mae_by_background_pitch"], new["mae_by_background_pitch"]
    lines += ["", f"MAE per background x pitch ({names[0]} -> {names[1]}):", ""]
    lines.append("| background | " + " | ".join(a.columns) + " |")
    lines.append("|---" * (len(a.columns) + 1) + "|")
    for bg in a.index:
        cells = [f"{a.loc[bg, c]:.3f} -> {b.loc[bg, c]:.3f}" for c in a.columns]
        lines.append(f"| {bg} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def force_table(forces: dict[str, pd.DataFrame]) -> str:
    """Median peak VS force (isolated) per food of ROBOT_FORCE, per table.

    Args:
      forces: table name -> peak_forces() of that table.

    Returns:
      Markdown: VS0 / VS90 force of each table and whether the median over
      both rolls lies within FORCE_BAND of the robot's force.
    """
    names = list(forces)
    lines = [
        "| food | robot list N | "
        + " | ".join(f"{n} VS0 / VS90 N" for n in names)
        + f" | within {FORCE_BAND}x |",
        "|---" * (len(names) + 3) + "|",
    ]
    for food, target in ROBOT_FORCE.items():
        cells, ok = [], []
        for n in names:
            f = forces[n]
            if food not in f.index:
                cells.append("-")
                continue
            vs = float(np.median(f.loc[food, ["VS0", "VS90"]]))
            cells.append(f"{f.loc[food, 'VS0']:.1f} / {f.loc[food, 'VS90']:.1f}")
            inside = target / FORCE_BAND <= vs <= FORCE_BAND * target
            ok.append("yes" if inside else "no")
        lines.append(
            f"| {food} | {target:.2f} | " + " | ".join(cells) + f" | {'/'.join(ok)} |"
        )
    return "\n".join(lines) + "\n"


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
        f"- TA isolated: sim {res['ta_isolated']['sim']:.3f}, robot "
        f"{res['ta_isolated']['real']:.3f} (target within 0.08)",
        "- mean success per background (sim / robot): "
        + ", ".join(
            f"{bg} {r.sim:.3f} / {r.real:.3f}"
            for bg, r in res["background_mean"].iterrows()
        ),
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


def report(sim_dir: pathlib.Path, baseline: pathlib.Path | None = None):
    """compare() and the report text of a `mjx-bite simulate --out` folder.

    Args:
      sim_dir: folder with skewer_outcomes.csv (and outcome_table.npz for the
        force table).
      baseline: folder of a table of the same instances and noise keys under
        another model variant (e.g. the position controller), or None; adds
        the comparison of the two.

    Returns:
      (compare() of sim_dir, markdown text).
    """
    from mjx_bite.outcome_table import load_table

    real = pd.read_csv(REAL)
    sim_dir = pathlib.Path(sim_dir)
    res = compare(_outcomes_csv(sim_dir), real)
    text = markdown(res)
    tables = {}
    if baseline is not None:
        baseline = pathlib.Path(baseline)
        base = compare(_outcomes_csv(baseline), real)
        text += "\n## Baseline vs this table (same instances and noise keys)\n\n"
        text += comparison_table(base, res, ("baseline", "this table"))
        if (baseline / "outcome_table.npz").exists():
            tables["baseline"] = load_table(baseline / "outcome_table.npz")
    if (sim_dir / "outcome_table.npz").exists():
        tables["this table"] = load_table(sim_dir / "outcome_table.npz")
    for measure, what in FORCE_MEASURES.items() if tables else ():
        forces = {n: peak_forces(t, measure) for n, t in tables.items()}
        text += f"\n## Median peak force of VS, isolated items: {what}\n\n"
        text += force_table(forces)
    trips = trip_shares(tables["this table"]) if "this table" in tables else None
    if trips is not None:
        text += "\n## Share of attempts that tripped (this table)\n\n"
        text += "| food | " + " | ".join(trips.columns) + " |\n"
        text += "|---" * (len(trips.columns) + 1) + "|\n"
        for food, row in trips.iterrows():
            text += f"| {food} | " + " | ".join(f"{v:.2f}" for v in row) + " |\n"
    return res, text


def _outcomes_csv(folder: pathlib.Path) -> pd.DataFrame:
    path = folder / "skewer_outcomes.csv"
    if not path.exists():
        raise ValueError(f"{path} not found: run `mjx-bite simulate --out {folder}`")
    return pd.read_csv(path)
