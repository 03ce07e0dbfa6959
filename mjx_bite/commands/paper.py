"""`mjx-bite paper`: every stage of the study into DIR/<stage>/ plus DIR/report.md.

Stages run in order (simulate, featurize, sweep, protocol, ope) through the shared
caches, so the sweep and protocol reuse the featurizer's table and networks. A
stage that finished is recorded in DIR/<stage>/stage.json with the hash of its
resolved config; a re-run with the same config skips it, so an interrupted run
resumes at the first unfinished stage. Every stage's config is validated before
the first one starts.
"""

from __future__ import annotations

import json
import pathlib
import time

import pandas as pd
from ml_collections import ConfigDict

from mjx_bite import specs
from mjx_bite.io import atomic_write_text, content_hash, write_provenance

STAGES = ("simulate", "featurize", "sweep", "protocol", "ope")


def _apply(target: ConfigDict, overrides: ConfigDict, prefix: str = "") -> None:
    for key, value in overrides.items():
        if key not in target:
            raise ValueError(f"full.{prefix}{key}: no such field in the paper config")
        if isinstance(value, ConfigDict):
            _apply(target[key], value, f"{prefix}{key}.")
        else:
            target[key] = value


def resolve(config: ConfigDict) -> dict[str, ConfigDict]:
    """The resolved config of each stage (the study's one `sim` everywhere)."""
    if config.scale not in ("cpu", "full"):
        raise ValueError(f"scale must be 'cpu' or 'full', got {config.scale!r}")
    cfg = ConfigDict(config.to_dict())  # an unlocked copy; the input stays as is
    if cfg.scale == "full":
        _apply(cfg, cfg.full)
    featurizer = ConfigDict(cfg.featurizer.to_dict())
    featurizer.sim = cfg.sim
    protocol = ConfigDict(cfg.protocol.to_dict())
    protocol.sim, protocol.featurizer = cfg.sim, ConfigDict(cfg.featurizer.to_dict())
    sweep = ConfigDict(cfg.sweep.to_dict())
    sweep.base.env.sim = cfg.sim
    for stage in (featurizer, protocol, sweep):
        stage.lock()
    return dict(
        simulate=cfg.sim,
        featurize=featurizer,
        sweep=sweep,
        protocol=protocol,
        ope=cfg.ope,
    )


def validate(stages: dict[str, ConfigDict]) -> None:
    """Checks every stage's config before any compute."""
    specs.sim_spec(stages["simulate"])
    specs.featurizer_spec(stages["featurize"])
    specs.sweep_spec(stages["sweep"])
    specs.protocol_spec(stages["protocol"])
    dims = tuple(stages["sweep"].base.env.featurizer.dims)
    for d in stages["sweep"].axes.dim:
        if d not in dims:
            raise ValueError(f"sweep.axes.dim has d={d}, not a featurizer width {dims}")
    if min(stages["ope"].sizes) < 1 or int(stages["ope"].num_reps) < 1:
        raise ValueError("ope.sizes and ope.num_reps must be positive")


def run(
    config: ConfigDict, out_dir: pathlib.Path, cache_dir, gif: bool = False
) -> None:
    """Runs (or reuses) every stage, then writes report.md."""
    from mjx_bite.commands import featurize, protocol, simulate, sweep

    stages = resolve(config)
    validate(stages)
    out_dir = pathlib.Path(out_dir)
    write_provenance(out_dir, config)
    runners = dict(
        simulate=lambda cfg, d: simulate.run(cfg, d, cache_dir, gif=gif),
        featurize=lambda cfg, d: featurize.run(cfg, d, cache_dir),
        sweep=lambda cfg, d: sweep.run(cfg, d, cache_dir),
        protocol=lambda cfg, d: protocol.run(cfg, d, cache_dir),
        ope=lambda cfg, d: _run_ope(cfg, d, out_dir / "simulate"),
    )
    timings = {}
    for name in STAGES:
        stage_dir = out_dir / name
        digest = content_hash(stages[name].to_dict())
        marker = stage_dir / "stage.json"
        if marker.exists() and json.loads(marker.read_text()).get("hash") == digest:
            print(f"[paper] {name}: finished earlier, reused")
            timings[name] = None
            continue
        print(f"[paper] {name} ...", flush=True)
        start = time.perf_counter()
        runners[name](stages[name], stage_dir)
        timings[name] = time.perf_counter() - start
        atomic_write_text(
            marker, json.dumps({"hash": digest, "seconds": timings[name]})
        )
    atomic_write_text(out_dir / "report.md", report(out_dir, stages, timings))
    print(f"[paper] wrote {out_dir}/report.md")


def _run_ope(config: ConfigDict, out_dir: pathlib.Path, outcome_dir) -> None:
    """DM / IPS / DR bias and variance against the simulator's ground truth."""
    from mjx_bite import ope_study

    table = pathlib.Path(outcome_dir) / "outcome_table.npz"
    mean_loss, food = ope_study.outcome_truth(table)
    ope_study.run_study(
        mean_loss,
        food,
        [int(n) for n in config.sizes],
        int(config.num_reps),
        int(config.seed),
        out_dir,
    )
    write_provenance(out_dir, config)


def _table(path: pathlib.Path, columns: list[str] | None = None, rows: int = 12) -> str:
    from mjx_bite.analysis.tables import to_markdown

    if not path.exists():
        return f"({path.name} missing)\n"
    df = pd.read_csv(path)
    if columns:
        df = df[[c for c in columns if c in df.columns]]
    return to_markdown(df.head(rows))


def report(out_dir: pathlib.Path, stages: dict, timings: dict) -> str:
    """report.md: each stage's main table and figure, and a short reading."""
    from mjx_bite.analysis.tables import row_label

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
        "## Simulated vs real outcomes (first rows)",
        "",
        _table(out_dir / "simulate" / "skewer_outcomes.csv"),
        "## Featurizer: predicted success vs food-mean baseline",
        "",
        _table(out_dir / "featurize" / "metrics.csv"),
        "![training](featurize/training_curves.png)",
        "",
        "SPANet-baseline policy on each food:",
        "",
        _table(out_dir / "featurize" / "baseline.csv", rows=40),
        "## Sweep on unseen foods (lowest regret first)",
        "",
        _table_sorted(out_dir / "sweep" / "summary.csv"),
        "![regret](sweep/regret_curves.png)",
        "",
        "## Robot protocol",
        "",
        _table(out_dir / "protocol" / "protocol_summary.csv"),
        "![protocol](protocol/protocol_actions.png)",
        "",
        *_beliefs_section(beliefs),
        "## Off-policy estimators vs ground truth",
        "",
        _table(out_dir / "ope" / "ope_bias_variance.csv", rows=40),
        "![ope](ope/ope_bias_variance.png)",
        "",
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
            f"{100 * lin.carrot_optimal_rate:.0f}% of carrot attempts. The OPE table "
            "shows the per-food direct method's herding bias, which does not shrink "
            "with more logged data, against the doubly robust estimate's variance."
            + _beliefs_reading(beliefs)
        ),
        "",
    ]
    return "\n".join(lines)


def _beliefs_section(beliefs: pd.DataFrame | None) -> list[str]:
    from mjx_bite.analysis.tables import to_markdown

    if beliefs is None:
        return []
    return [
        "What the warm start predicted for each phase food before any attempt "
        "(`prior_rows`: the attempts the prior weighs as):",
        "",
        to_markdown(beliefs.head(24)),
    ]


def _beliefs_reading(beliefs: pd.DataFrame | None) -> str:
    if beliefs is None:
        return ""
    ripe = beliefs[beliefs.food == "banana_ripe"].set_index("action")
    if not {"VS0", "TA0"} <= set(ripe.index):
        return ""
    vs, ta = ripe.loc["VS0"], ripe.loc["TA0"]
    return (
        f" Before any attempt the warm start predicted ripe banana's VS0 at "
        f"{vs.prior_success:.2f} and TA0 at {ta.prior_success:.2f} (true "
        f"{vs.true_success:.2f} and {ta.true_success:.2f}), weighing as "
        f"{ripe.prior_rows.min():.0f}-{ripe.prior_rows.max():.0f} attempts per "
        "action: 27 ripe-banana attempts move it little."
    )


def _table_sorted(path: pathlib.Path) -> str:
    from mjx_bite.analysis.tables import SHORT_COLUMNS, to_markdown

    df = pd.read_csv(path).sort_values("regret_mean").head(15)
    return to_markdown(df[SHORT_COLUMNS])
