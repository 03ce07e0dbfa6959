"""`mjx-bite sweep`: a sweep config file -> summary.csv, summary.md, curves, plots."""

from __future__ import annotations

import pathlib

from ml_collections import ConfigDict

from mjx_bite.analysis.tables import to_markdown


def run(config: ConfigDict, out_dir: pathlib.Path, cache_dir, flags: dict) -> None:
    """Runs the sweep and prints the summary table."""
    del flags
    from mjx_bite.api import execute_sweep

    summary = execute_sweep(config, out_dir, cache_dir)
    cols = [
        "algorithm",
        "alpha",
        "reg",
        "epsilon",
        "dim",
        "num_seeds",
        "regret_mean",
        "regret_ci95",
        "final_success_mean",
    ]
    print(to_markdown(summary[cols]))
    print(f"wrote {out_dir}/summary.csv, summary.md, curves.npz, regret_curves.png")
