"""Where the study's time goes: per-stage seconds, compile / compute / I/O, shares.

Two parts (`--part`):

- `study`: runs `mjx-bite paper` at a reduced full-scale shape (the full
  config's code paths: widths up to 2048, the pooled coordinates, the warm
  start, the protocol at d = 2048, with fewer instances, seeds, grid points and
  rounds; the protocol's frontier left out) into OUT/study and prints each
  stage's stage.json profile (seconds, compile seconds, work) with its share of
  the total. Finished chunks are reused from the cache's sweep_chunks: delete
  that folder for a timing.
- `protocol`: the protocol stage alone (`commands.protocol.run`) at d = 2048
  and 1000 seeds over a table of I instances per food and background x S seeds.
  The table and contexts are synthetic (random outcome rates per instance and
  action, random unit-norm contexts with V views), so it takes no simulation or
  featurizer training, and the stage runs its own code on them unchanged. It
  prints the time split into the warm start (`warm_start_prior`, of which the
  per-arm sums `prior_from_data`), the learners (`run_protocol`, of which the
  warm-started initial states, XLA compiles and the wait for results in
  `sharding.gather`), the beliefs (`prior_beliefs`), the file reads and writes
  (mjx_bite.io) and the rest (summaries, plots, writes), and copies
  protocol_summary.csv to OUT for a byte comparison between trees.

    PYTHONPATH=. python scripts/profile_stages.py --part protocol --out OUT
    PYTHONPATH=. python scripts/profile_stages.py --part study --out OUT
"""

from __future__ import annotations

import argparse
import collections
import functools
import inspect
import json
import pathlib
import shutil
import time

import jax
import numpy as np

COMPILE_EVENTS = ("backend_compile", "tracing", "lowering")


class Clock:
    """Seconds accumulated per label, plus XLA compile seconds (jax.monitoring)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = collections.defaultdict(float)
        jax.monitoring.register_event_duration_secs_listener(self._on_event)

    def _on_event(self, event: str, duration: float, **_) -> None:
        if any(name in event for name in COMPILE_EVENTS):
            self.seconds["compile"] += duration

    def wrap(self, module, name: str, label: str, block: bool = False) -> None:
        """Times every call of module.name under `label` (block: until its
        results are computed, where it returns them before they are)."""
        fn = getattr(module, name)

        @functools.wraps(fn)
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                out = fn(*args, **kwargs)
                return jax.block_until_ready(out) if block else out
            finally:
                self.seconds[label] += time.perf_counter() - start

        # a class's staticmethod stays one (sharding.BatchMesh.gather)
        if isinstance(inspect.getattr_static(module, name), staticmethod):
            timed = staticmethod(timed)
        setattr(module, name, timed)


def synthetic_inputs(
    instances: int,
    seeds: int,
    dim: int,
    views: int,
    seed: int,
    unseen: tuple = ("banana", "banana_unripe", "banana_ripe"),
):
    """(OutcomeTable, ContextTable): every food x background x `instances` rows.

    The outcome table depends on `seed` alone (drawn first), the contexts also
    on `dim`; `unseen` foods are marked unseen in the ContextTable."""
    from mjx_bite.configs_loader import load_sibling_module
    from mjx_bite.constants import BACKGROUNDS
    from mjx_bite.outcome_table import OutcomeTable
    from mjx_bite.perception.contexts import ContextTable

    root = pathlib.Path(__file__).resolve().parents[1]
    foods = tuple(load_sibling_module(str(root / "configs" / "x.py"), "foods.py").FOODS)
    rng = np.random.default_rng(seed)
    food = np.repeat(np.arange(len(foods)), len(BACKGROUNDS) * instances)
    background = np.tile(np.repeat(np.arange(len(BACKGROUNDS)), instances), len(foods))
    n = food.size
    rate = rng.beta(1.0, 1.5, size=(n, 6, 1))
    success = rng.uniform(size=(n, 6, seeds)) < rate
    valid = rng.uniform(size=(n, 6, seeds)) > 0.02
    zeros = np.zeros((n, 6, seeds), np.float32)
    table = OutcomeTable(
        success=success,
        valid=valid,
        food=food.astype(np.int32),
        background=background.astype(np.int32),
        shape=np.zeros(n, np.int32),
        half_size=np.full((n, 3), 0.01, np.float32),
        yaw=np.zeros(n, np.float32),
        xy=np.zeros((n, 2), np.float32),
        peak_axial_force=zeros,
        embedded_depth=zeros,
        insertion_slip=zeros,
        haptic=np.zeros((n, 6, seeds, 1, 6), np.float32),
        food_names=foods,
    )
    v = rng.normal(size=(n, views, dim)).astype(np.float32)
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    ctx = ContextTable(
        features=v[:, 0],
        food=np.asarray(foods)[food],
        background=np.asarray(BACKGROUNDS)[background],
        instance=np.arange(n),
        seen=np.array([foods[f] not in unseen for f in food]),
        split=np.full(n, "train"),
        pred_success=np.zeros((n, 6), np.float32),
        views=v,
    )
    return table, ctx


def profile_protocol(args) -> str:
    """Runs the protocol stage on synthetic inputs; returns the report table."""
    from mjx_bite import io, learner_rows, protocol, sharding
    from mjx_bite.commands import protocol as command
    from mjx_bite.configs_loader import load_config_file
    from mjx_bite.envs import table as table_env

    root = pathlib.Path(__file__).resolve().parents[1]
    config = load_config_file(str(root / "configs" / "protocol.py"))
    config.dim, config.num_seeds = int(args.dim), int(args.num_seeds)
    if args.strength is not None:  # e.g. an older tree whose default differs
        config.prior.strength = float(args.strength)
    if "frontier" in config:  # the stage's own learners only, as its profile reports
        config.frontier.forms = ()
    table, ctx = synthetic_inputs(args.instances, args.seeds, args.dim, 4, 0)
    clock = Clock()
    clock.wrap(command, "warm_start_prior", "warm start")
    clock.wrap(table_env.bandits, "prior_from_data", "  per-arm sums")
    clock.wrap(protocol, "run_protocol", "learners")
    if hasattr(learner_rows, "StartCache"):  # older trees: within the gather
        clock.wrap(learner_rows.StartCache, "get", "  initial states", block=True)
    clock.wrap(sharding.BatchMesh, "gather", "  wait in gather")
    clock.wrap(protocol, "prior_beliefs", "beliefs")
    out = pathlib.Path(args.out)
    stage = out / "protocol"
    io_clock = getattr(io, "io_seconds", lambda: float("nan"))  # nan: older trees
    start, io_before = time.perf_counter(), io_clock()
    command.run(config, stage, args.cache_dir, table=table, contexts=ctx)
    total = time.perf_counter() - start
    s = clock.seconds
    s["file I/O"] = io_clock() - io_before
    shutil.copyfile(stage / "protocol_summary.csv", out / "protocol_summary.csv")
    parts = ["warm start", "  per-arm sums", "learners", "  initial states"]
    parts += ["  wait in gather", "compile", "beliefs", "file I/O"]
    rest = total - s["warm start"] - s["learners"] - s["beliefs"]
    seen = int(ctx.seen.sum())
    lines = [
        f"protocol stage, d = {args.dim}, {args.num_seeds} seeds, "
        f"{table.success.shape[0]} instances ({args.instances} per food and "
        f"background, {seen} seen) x {args.seeds} seeds",
        "",
        "| part | seconds | share |",
        "|---|---:|---:|",
    ]
    for label in parts:
        lines.append(f"| {label} | {s[label]:.1f} | {s[label] / total:.0%} |")
    lines.append(f"| rest (summary, plots, writes) | {rest:.1f} | {rest / total:.0%} |")
    lines.append(f"| **total** | **{total:.1f}** | |")
    return "\n".join(lines)


def profile_study(args) -> str:
    """Runs `mjx-bite paper` at a reduced full-scale shape; returns the table."""
    from mjx_bite.commands import paper
    from mjx_bite.configs_loader import load_config_file

    root = pathlib.Path(__file__).resolve().parents[1]
    config = load_config_file(str(root / "configs" / "paper.py"))
    config.scale = "full"
    full = config.full
    full.sim.num_instances, full.sim.num_seeds = args.instances, args.seeds
    full.sim.chunk_size = 128
    full.sweep.num_seeds, full.sweep.base.horizon = 8, 100
    axes = full.sweep.axes
    axes.alpha, axes.epsilon, axes.reg = (0.05,), (0.0, 0.1), (100.0,)
    full.protocol.num_seeds = args.num_seeds
    # the frontier (90 settings, dlinucb's dense d = 2048 among them) is a study
    # of its own, far past this CPU at full scale; the protocol part leaves it
    # out too
    config.protocol.frontier.forms = ()
    full.ope.sizes, full.ope.num_reps = (100, 1000), 50
    out = pathlib.Path(args.out) / "study"
    start = time.perf_counter()
    paper.run(config, out, args.cache_dir)
    total = time.perf_counter() - start
    lines = ["| stage | seconds | share | compile s | I/O s | work |"]
    lines.append("|---|---:|---:|---:|---:|---|")
    for name in paper.STAGES:
        info = json.loads((out / name / "stage.json").read_text())
        sec = info.get("seconds") or 0.0
        work = ", ".join(f"{k} {v:,}" for k, v in info.get("work", {}).items())
        comp = info.get("compile_seconds", float("nan"))
        io_s = info.get("io_seconds", float("nan"))
        share = sec / total
        lines.append(
            f"| {name} | {sec:.1f} | {share:.0%} | {comp:.1f} | {io_s:.1f} | {work} |"
        )
    lines.append(f"| **total** | **{total:.1f}** | | | | |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("protocol", "study"), default="protocol")
    parser.add_argument("--out", type=pathlib.Path, required=True)
    parser.add_argument("--cache-dir", default=None)
    parser.add_argument("--instances", type=int, default=16)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--dim", type=int, default=2048)
    parser.add_argument("--num-seeds", type=int, default=1000)
    parser.add_argument(
        "--strength", type=float, default=None, help="protocol prior.strength"
    )
    args = parser.parse_args()
    from mjx_bite.io import atomic_write_text, enable_compilation_cache

    enable_compilation_cache(args.cache_dir)
    args.out.mkdir(parents=True, exist_ok=True)
    text = (profile_protocol if args.part == "protocol" else profile_study)(args)
    print(text)
    atomic_write_text(args.out / f"profile_{args.part}.md", text + "\n")


if __name__ == "__main__":
    main()
