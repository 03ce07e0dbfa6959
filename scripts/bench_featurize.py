"""Times `mjx-bite featurize` on the 2-core CPU and reports its quality numbers.

usage: PYTHONPATH=. python scripts/bench_featurize.py [--synthetic N] [--dims 32,64,128]
           [--num-instances I] [--num-seeds S] [--config.train.epochs=100 ...]
           [--epochs E] [--report FILE] [--jax-cache DIR]

Runs the featurize command (fresh perception cache) on the simulation's table at
configs/sim.py's default instance count, or with --synthetic N on the synthetic
stand-in table (mjx_bite/perception/synthetic.py, N instances per food and
background, 8 seeds). Prints one markdown table (wall time, then per width:
held-out success MAE of the network and of the per-food mean, nearest-centroid
probe accuracy, SPANet-baseline expected success on each unseen food) and
appends it to --report. --jax-cache defaults to a fresh folder (cold compiles).
"""

import argparse
import os
import pathlib
import tempfile
import time

parser = argparse.ArgumentParser()
parser.add_argument("--synthetic", type=int, default=0)
parser.add_argument("--dims", default="32,64,128,256,512,1024,2048")
parser.add_argument("--epochs", type=int, default=0, help="0: config default")
parser.add_argument("--variant", default="", help="featurizer config variant")
parser.add_argument("--num-instances", type=int, default=0, help="sim override")
parser.add_argument("--num-seeds", type=int, default=0, help="sim override")
parser.add_argument("--report", default="bench_featurize.md")
parser.add_argument("--jax-cache", default="")
args, overrides = parser.parse_known_args()  # --config.train.epochs=2 ...

import jax  # noqa: E402

tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench_featurize_"))
from mjx_bite.io import enable_compilation_cache  # noqa: E402

enable_compilation_cache(folder=args.jax_cache or tmp / "jax")

import pandas as pd  # noqa: E402

from mjx_bite import inputs, specs  # noqa: E402
from mjx_bite.commands import featurize  # noqa: E402
from mjx_bite.configs_loader import load_with_overrides  # noqa: E402
from mjx_bite.io import cache_root  # noqa: E402


def load_config():
    spec = "configs/featurizer.py" + (f":{args.variant}" if args.variant else "")
    return load_with_overrides(spec, overrides)


def main() -> None:
    cfg = load_config()
    cfg.dims = tuple(int(d) for d in args.dims.split(","))
    if args.epochs:
        cfg.train.epochs = args.epochs
    if args.num_instances:
        cfg.sim.num_instances = args.num_instances
    if args.num_seeds:
        cfg.sim.num_seeds = args.num_seeds
    table = None
    source = f"simulation (num_instances={cfg.sim.num_instances}, "
    source += f"num_seeds={cfg.sim.num_seeds})"
    if args.synthetic:
        from mjx_bite.perception import synthetic

        table = synthetic.synthetic_table(
            0, instances_per_cell=args.synthetic, num_seeds=8
        )
        source = f"synthetic ({args.synthetic} per cell, 8 seeds)"
    else:  # simulate (or load) first so the timing below is featurize only
        table = inputs.load_or_simulate(specs.sim_spec(cfg.sim), cache_root())
    num = len(table.food)
    t0 = time.perf_counter()
    featurize.run(cfg, tmp / "out", tmp / "cache", table)
    wall = time.perf_counter() - t0
    metrics = pd.read_csv(tmp / "out" / "metrics.csv")
    base = pd.read_csv(tmp / "out" / "baseline.csv")
    unseen = [f for f in cfg.unseen if f in set(base.food)]
    lines = [
        f"## featurize: {source}, N={num}, dims={args.dims}, "
        f"epochs={cfg.train.epochs}, res={cfg.render.resolution}",
        "",
        f"wall time {wall:.1f} s on {jax.devices()[0].device_kind} "
        f"({jax.default_backend()}; host {os.cpu_count()} CPU cores, "
        f"load average {os.getloadavg()[0]:.1f}; cold JAX cache: "
        f"{not args.jax_cache}); outputs in {tmp / 'out'}",
        "",
        "| variant | d | MAE net | MAE linear | MAE food mean | probe acc | "
        + " | ".join(f"base {f}" for f in unseen)
        + " |",
        "|---" * (6 + len(unseen)) + "|",
    ]
    for row in metrics.itertuples():
        sel = base[base.dim == row.dim].set_index("food").expected_success
        cells = (
            " | ".join(f"{sel[f]:.3f}" for f in unseen)
            if row.variant == "spanet"
            else " | ".join("" for _ in unseen)
        )
        # blank, as in metrics.csv, where the variant has no network head of its own
        net = "" if pd.isna(row.mae_net) else f"{row.mae_net:.4f}"
        lines.append(
            f"| {row.variant} | {row.dim} | {net} | {row.mae_linear:.4f} | "
            f"{row.mae_food_mean:.4f} | {row.probe_accuracy:.3f} | {cells} |"
        )
    oracle = base[base.dim == base.dim.min()].set_index("food").oracle_success
    lines += [
        "",
        "oracle success: " + ", ".join(f"{f} {oracle[f]:.3f}" for f in unseen),
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    with open(args.report, "a") as f:
        f.write(text + "\n")


if __name__ == "__main__":
    main()
