"""`mjx-bite sweep`: a sweep config file -> summary.csv, summary.md, curves, plots."""

from __future__ import annotations

import pathlib

from ml_collections import ConfigDict

from mjx_bite.analysis.tables import SHORT_COLUMNS, to_markdown


def run(config: ConfigDict, out_dir: pathlib.Path | None, cache_dir) -> None:
    """Runs the sweep and prints the summary table (out_dir None: writes nothing)."""
    from mjx_bite.api import execute_sweep

    summary = execute_sweep(config, out_dir, cache_dir)
    if out_dir is None:
        return
    print(to_markdown(summary[SHORT_COLUMNS]))
    print(f"wrote {out_dir}/summary.csv, summary.md, curves.npz, regret_curves.png")
