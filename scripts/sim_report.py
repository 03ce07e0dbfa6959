"""Simulated vs real skewering success: tables, acceptance numbers, plot, snapshots.

Reads DIR/skewer_outcomes.csv written by `mjx-bite simulate --out DIR` and
compares it with the real robot file, per food x action pooled over
backgrounds and per background: mean absolute error, best-pitch agreement on
the 16 SPANet foods (a pitch's success is that of its better roll; right when
the real success of the simulated best pitch is within 0.09 of the real best),
banana TA near the wall vs isolated, and the paper's banana figures. Writes
REPORT/sim_report.md, REPORT/sim_vs_real.png, and with --snapshots PNGs of the
six actions on two foods (insertion and lift) into docs/images/.

  PYTHONPATH=. python scripts/sim_report.py --sim DIR --out REPORT [--snapshots]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys

import numpy as np
import pandas as pd

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
REAL = ROOT / "mjx_bite/data/real_skewer_outcomes.csv"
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
PITCHES = ("VS", "TV", "TA")
PAPER = {"banana_unripe": (0.33, 0.27, 0.30), "banana_ripe": (0.0, 0.0, 0.83)}
# per-food forces (N) of the robot's feeding config, commented out since 2018;
# read as what skewering each food takes (the insertion-force target)
ROBOT_FORCE = {
    "apple": 11.75,
    "banana": 6.13,
    "bell_pepper": 20.99,
    "broccoli": 21.63,
    "cauliflower": 21.63,
    "cantaloupe": 7.37,
    "carrot": 22.49,
    "celery": 17.48,
    "cherry_tomato": 11.36,
    "grape": 9.07,
    "strawberry": 6.63,
}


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
    # mean success per background and TA on isolated items, over the rows the
    # robot file has (sim and robot side by side)
    rows = res["per_background"].reset_index()
    res["background_mean"] = rows.groupby("background")[["real", "sim"]].mean()
    ta = rows[(rows.pitch == "TA") & (rows.background == "isolated")]
    res["ta_isolated"] = {"real": float(ta.real.mean()), "sim": float(ta.sim.mean())}
    res["joined"] = joined
    return res


def peak_forces(table_path: pathlib.Path) -> pd.DataFrame:
    """Median over attempts of the peak sensor force norm, per food x action,
    isolated items, from outcome_table.npz's haptic trace (sample means)."""
    from mjx_bite.outcome_table import load_table

    t = load_table(table_path)
    peak = np.linalg.norm(t.haptic[..., :3], axis=-1).max(axis=-1)  # [N, 6, S]
    iso = t.background == 0
    out = {}
    for f, name in enumerate(t.food_names):
        rows = iso & (t.food == f)
        if rows.any():
            out[name] = np.median(peak[rows], axis=(0, 2))  # [6]
    return pd.DataFrame(out, index=list(ACTIONS)).T


ACTIONS = ("VS0", "VS90", "TV0", "TV90", "TA0", "TA90")


def mechanism_table(base: dict, new: dict, names=("baseline", "new")) -> str:
    """Old vs new on the same instances and noise keys: the acceptance numbers
    and the MAE per background x pitch of each, with the change."""
    lines = [
        f"| number | {names[0]} | {names[1]} | change |",
        "|---|---|---|---|",
    ]

    def row(label, a, b):
        lines.append(f"| {label} | {a:.3f} | {b:.3f} | {b - a:+.3f} |")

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
    )
    a, b = base["mae_by_background_pitch"], new["mae_by_background_pitch"]
    lines += ["", "MAE per background x pitch (baseline -> new):", ""]
    lines.append("| background | " + " | ".join(a.columns) + " |")
    lines.append("|---" * (len(a.columns) + 1) + "|")
    for bg in a.index:
        cells = [f"{a.loc[bg, c]:.3f} -> {b.loc[bg, c]:.3f}" for c in a.columns]
        lines.append(f"| {bg} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def force_table(forces: dict[str, pd.DataFrame]) -> str:
    """Median peak VS force (isolated) per food against ROBOT_FORCE."""
    names = list(forces)
    lines = [
        "| food | robot list N | "
        + " | ".join(f"{n} VS0 / VS90 N" for n in names)
        + " | within 1.5x |",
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
            ok.append("yes" if target / 1.5 <= vs <= 1.5 * target else "no")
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
    cols = [
        c
        for c in ("VS0", "VS90", "TV0", "TV90", "TA0", "TA90")
        if ("real", c) in wide.columns
    ]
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


def snapshots(out_dir: pathlib.Path, foods=("banana_ripe", "carrot")) -> list:
    """PNG of the six actions on each food at the insertion and the lift."""
    import jax
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from configs import foods as foods_config
    from mjx_bite import sim
    from mjx_bite.sim import render, skewer
    from mjx_bite.sim import scene as scene_lib

    library = sim.make_library(foods_config.FOODS)
    table = sim.food_table(library)
    scn = sim.make_scene(sim.SceneSpec())
    params = skewer.SimParams(backgrounds=scene_lib.background_arrays())
    paths = []
    for food in foods:
        inst = sim.sample_instances(
            jax.random.key(0), table, np.array([table.names.index(food)]), np.array([0])
        )
        out, trace = skewer.trace_actions(
            scn, params, sim.take(inst, 0), jax.random.key(1)
        )
        fig, axes = plt.subplots(2, 6, figsize=(15, 5.4), dpi=90)
        for a, name in enumerate(sim.ACTION_NAMES):
            tr = jax.tree.map(lambda x, a=a: x[a], trace)
            ins = int(np.argmin(np.asarray(tr.target)[:, 2]))  # deepest = inserted
            ok = "ok" if out.success[a] else "fail"
            render.draw(axes[0, a], scn.mj_model, tr, ins, f"{name} insert")
            render.draw(
                axes[1, a], scn.mj_model, tr, tr.qpos.shape[0] - 1, f"{name} lift: {ok}"
            )
        fig.suptitle(f"{food}: the six actions (side view)")
        fig.tight_layout()
        path = out_dir / f"actions_{food}.png"
        fig.savefig(path)
        plt.close(fig)
        paths.append(path)
    return paths


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", required=True, help="folder with skewer_outcomes.csv")
    ap.add_argument("--out", default="sim_report")
    ap.add_argument(
        "--baseline", default=None,
        help="folder of a table of the same instances and noise keys under "
        "another model variant (e.g. the position controller): adds the "
        "old-vs-new comparison",
    )  # fmt: skip
    ap.add_argument("--snapshots", action="store_true")
    ap.add_argument("--images", default=str(ROOT / "docs/images"))
    args = ap.parse_args()
    sim_csv = pathlib.Path(args.sim) / "skewer_outcomes.csv"
    if not sim_csv.exists():
        raise ValueError(
            f"{sim_csv} not found: run `mjx-bite simulate --out {args.sim}`"
        )
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res = compare(pd.read_csv(sim_csv), pd.read_csv(REAL))
    from mjx_bite.io import atomic_write_text

    text = markdown(res)
    forces = {}
    if args.baseline:
        base_dir = pathlib.Path(args.baseline)
        base = compare(pd.read_csv(base_dir / "skewer_outcomes.csv"), pd.read_csv(REAL))
        text += "\n## Baseline vs this table (same instances and noise keys)\n\n"
        text += mechanism_table(base, res)
        if (base_dir / "outcome_table.npz").exists():
            forces["baseline"] = peak_forces(base_dir / "outcome_table.npz")
    table_npz = pathlib.Path(args.sim) / "outcome_table.npz"
    if table_npz.exists():
        forces["this table"] = peak_forces(table_npz)
        text += "\n## Median peak sensor force of VS, isolated items\n\n"
        text += force_table(forces)
    atomic_write_text(out / "sim_report.md", text)
    plot(res, out / "sim_vs_real.png")
    print(text)
    if args.snapshots:
        images = pathlib.Path(args.images)
        images.mkdir(parents=True, exist_ok=True)
        for p in snapshots(images):
            print(f"wrote {p}")
    print(f"wrote {out}/sim_report.md and sim_vs_real.png")


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    main()
