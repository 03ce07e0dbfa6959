"""`mjx-bite featurize`: crops -> SPANet-style features -> DIR/contexts_d{d}.npz.

Writes, per width d: contexts_d{d}.npz (one trained network per d),
contexts_pca_d{d}.npz and contexts_randproj_d{d}.npz (PCA / fixed random
projection of the widest network's features), plus baseline.csv
(food,dim,expected_success,oracle_success: the SPANet-baseline policy, argmax of
the network's predicted success, and each instance's best action, pooled over
backgrounds), metrics.csv (held-out success MAE of the network's head, of a
ridge fit on the features and of the per-food mean; nearest-centroid probe
accuracy), training_curves.png,
example_crops.png, config.json and provenance.json.

Feature normalisation (sets what LinUCB's alpha and reg mean): each feature set
is scaled by one scalar so that the mean norm over the training instances
(seen foods, split "train") is 1, ||x|| ~ 1 on average; see
mjx_bite/perception/contexts.py.
"""

from __future__ import annotations

import csv
import io
import pathlib

import numpy as np

from mjx_bite import inputs, specs
from mjx_bite.io import atomic_write_text, write_provenance
from mjx_bite.perception import contexts, figures, pipeline
from mjx_bite.perception.table import success_rate


def _tqdm_factory(bars: list):
    from tqdm.auto import tqdm

    def make(label: str, total: int):
        bar = tqdm(total=total, desc=label, leave=True)
        bars.append(bar)

        def update(n: int) -> None:
            bar.update(n)
            if bar.n >= total:
                bar.close()

        return update

    return make


def metrics_rows(result: pipeline.Featurized, rates: np.ndarray) -> list[dict]:
    """One row per (variant, d): held-out success MAE and probe accuracy.

    mae_net is the network's own success head, so only the spanet rows have
    one (the PCA and projection variants reuse the widest network's head: the
    same number on every row, left blank); mae_linear is a ridge fit on each
    variant's features, comparable across all rows.
    """
    rows = []
    sets = {"spanet": result.contexts, "pca": result.pca, "randproj": result.randproj}
    for variant, by_dim in sets.items():
        for d, ctx in sorted(by_dim.items()):
            mae, mae_food = contexts.heldout_mae(ctx, rates)
            rows.append(
                dict(
                    variant=variant,
                    dim=d,
                    mae_net=mae if variant == "spanet" else None,
                    mae_linear=contexts.heldout_linear_mae(ctx, rates),
                    mae_food_mean=mae_food,
                    probe_accuracy=contexts.probe_accuracy(ctx),
                    finite=bool(np.isfinite(ctx.features).all()),
                )
            )
    return rows


def _csv_text(rows: list[dict], columns: tuple[str, ...]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: row[c] for c in columns})
    return buf.getvalue()


def run(config, out_dir: pathlib.Path, cache_dir: pathlib.Path, table=None) -> None:
    """Runs the featurize stage (see the module docstring for the outputs).

    table: the OutcomeTable when the caller holds it (default: config.sim's,
    through the simulation's cache). out_dir None: compute (and cache) only,
    write no output.
    """
    spec = specs.featurizer_spec(config)
    if table is None:
        table = inputs.load_or_simulate(specs.sim_spec(config.sim), cache_dir)
    pipeline.validate(spec, table)
    if out_dir is not None:
        out_dir = pathlib.Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
    bars: list = []
    try:
        result = pipeline.featurize(table, spec, cache_dir, _tqdm_factory(bars))
    finally:
        for bar in bars:
            bar.close()
    if out_dir is None:
        return
    rates = success_rate(table).astype(np.float32)
    for d, ctx in result.contexts.items():
        contexts.save_contexts(out_dir / f"contexts_d{d}.npz", ctx)
    for variant in ("pca", "randproj"):
        for d, ctx in getattr(result, variant).items():
            contexts.save_contexts(out_dir / f"contexts_{variant}_d{d}.npz", ctx)
    base = [
        r
        for d, ctx in sorted(result.contexts.items())
        for r in contexts.baseline_rows(ctx, rates, d)
    ]
    atomic_write_text(
        out_dir / "baseline.csv",
        _csv_text(base, ("food", "dim", "expected_success", "oracle_success")),
    )
    rows = metrics_rows(result, rates)
    atomic_write_text(
        out_dir / "metrics.csv",
        _csv_text(
            rows,
            (
                "variant",
                "dim",
                "mae_net",
                "mae_linear",
                "mae_food_mean",
                "probe_accuracy",
                "finite",
            ),
        ),
    )
    food_mean = rows[0]["mae_food_mean"] if rows else float("nan")
    figures.training_curves(out_dir / "training_curves.png", result.curves, food_mean)
    any_ctx = next(iter(result.contexts.values()))
    figures.example_crops(
        out_dir / "example_crops.png",
        result.rgbd,
        any_ctx.food,
        any_ctx.seen,
        int(config.examples_per_food),
    )
    write_provenance(out_dir, config)
