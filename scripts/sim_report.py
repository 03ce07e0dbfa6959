"""Simulated vs real skewering success: tables, acceptance numbers, plot, snapshots.

Reads DIR/skewer_outcomes.csv written by `mjx-bite simulate --out DIR` and
compares it with the real robot file, per food x action pooled over
backgrounds and per background: mean absolute error, best-pitch agreement on
the 16 SPANet foods (a pitch's success is that of its better roll; right when
the real success of the simulated best pitch is within 0.09 of the real best),
banana TA near the wall vs isolated, the paper's banana figures, mean success
per background and TA on isolated items (sim and robot), and the median peak
wrist-sensor force of VS on isolated items against the robot's per-food list.
With --baseline BASE (a table of the same instances and noise keys under
another model variant, e.g. the position controller) it adds the comparison
of the two. Writes REPORT/sim_report.md, REPORT/sim_vs_real.png, and with
--snapshots PNGs of the six actions on two foods (insertion and lift) into
docs/images/. The numbers are mjx_bite.analysis.fidelity's.

  PYTHONPATH=. python scripts/sim_report.py --sim DIR --out REPORT \
      [--baseline BASE] [--snapshots]
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from mjx_bite.analysis.fidelity import (  # noqa: E402,F401
    REAL,
    compare,
    comparison_table,
    force_table,
    markdown,
    peak_forces,
    plot,
    report,
)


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
        "comparison of the two",
    )  # fmt: skip
    ap.add_argument("--snapshots", action="store_true")
    ap.add_argument("--images", default=str(ROOT / "docs/images"))
    args = ap.parse_args()
    baseline = None if args.baseline is None else pathlib.Path(args.baseline)
    res, text = report(pathlib.Path(args.sim), baseline)  # checks both folders
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from mjx_bite.io import atomic_write_text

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
