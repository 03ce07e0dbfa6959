"""Closed-loop LiveEnv vs the outcome-table TableEnv: same learners, same rounds.

Runs the sweep config (default sweeps/live_check.py) three times on the same
seeds: env "table" (outcomes looked up), env "live" with noise "table" (the
table's rollouts re-run inside the learners' scan) and env "live" with noise
"fresh" (new execution noise every round), then prints and writes a table of
mean realised loss, final success and regret per learner setting, with the
differences from the table env in units of their standard error (|z| < 2-3 is
agreement within sampling error).

    PYTHONPATH=. python scripts/live_vs_table.py --out results/live
    # GPU scale:
    PYTHONPATH=. python scripts/live_vs_table.py --out $OUT \
        --config.num_seeds=1024 --config.base.horizon=64
"""

from __future__ import annotations

import argparse
import os
import pathlib
import platform
import sys
import time

import jax

from mjx_bite.io import enable_compilation_cache  # noqa: E402

enable_compilation_cache()  # <cache root>/jax, as the CLI

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from mjx_bite.analysis.tables import to_markdown  # noqa: E402
from mjx_bite.api import execute_sweep  # noqa: E402
from mjx_bite.configs_loader import load_with_overrides  # noqa: E402
from mjx_bite.io import atomic_write_text  # noqa: E402

VARIANTS = (("table", None), ("live", "table"), ("live", "fresh"))
METRICS = ["final_success_mean", "final_success_ci95", "regret_mean", "regret_ci95"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="sweeps/live_check.py")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("."))
    args, overrides = ap.parse_known_args()  # --config.KEY=VALUE ...
    rows = []
    for env_name, noise in VARIANTS:
        cfg = load_with_overrides(args.config, overrides)
        cfg.base.env.name = env_name
        if noise is not None:
            cfg.base.env.noise = noise
        t0 = time.perf_counter()
        df = execute_sweep(cfg, progress=False)
        seconds = time.perf_counter() - t0
        df = df[~df.algorithm.isin(("uniform", "oracle"))].copy()
        df.insert(0, "env", env_name if noise is None else f"live/{noise}")
        df["seconds"] = seconds
        rows.append(df)
        print(f"{df.env.iloc[0]}: {seconds:.1f} s", flush=True)
    table = pd.concat(rows, ignore_index=True)
    keys = ["algorithm", "alpha", "reg", "epsilon", "dim"]
    ref = table[table.env == "table"][keys + METRICS]
    joined = table.merge(ref, on=keys, how="left", suffixes=("", "_table"))
    for metric, ci in zip(METRICS[::2], METRICS[1::2]):
        # a CI half-width is 1.96 standard errors of the mean over seeds
        pooled = np.hypot(joined[ci], joined[f"{ci}_table"]) / 1.96
        diff = joined[metric] - joined[f"{metric}_table"]
        table[f"z_{metric}"] = np.where(pooled > 0, diff / np.maximum(pooled, 1e-12), 0)
    cols = ["env", *keys, "num_seeds", "horizon", "cum_loss_mean", *METRICS,
            "z_final_success_mean", "z_regret_mean", "seconds"]  # fmt: skip
    device = jax.devices()[0]
    header = (
        f"# LiveEnv vs TableEnv\n\ndevice: {device.device_kind} ({device.platform}); "
        f"host: {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores\n\n"
    )
    text = header + to_markdown(table[cols]) + "\n"
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(args.out / "live_vs_table.md", text)
    atomic_write_text(args.out / "live_vs_table.csv", table[cols].to_csv(index=False))


if __name__ == "__main__":
    main()
