"""Where the paper grid's time goes: the full config's sweep stage, reduced.

Runs `mjx-bite paper`'s sweep stage (`commands.sweep.run` on the stage config
that `--config.scale=full` resolves to: the widths 32, 128, 512 and 2048, the
warm start, the pooled coordinates where the pool is narrower than d') with
fewer grid points, seeds and rounds, over a synthetic outcome table and
contexts (`profile_stages.synthetic_inputs`, the sweep's unseen foods), so it
takes no simulation or featurizer training and every tree sees the same inputs.
It prints the time split into the environment and its warm start, the learners
(`run_grid`: chunk sizing, initial states, the wait for results), the
baselines, the summaries and the writes, plus XLA compile seconds and the
number of programs compiled, and copies summary.csv, summary.md and curves.npz
to OUT for a byte comparison between trees. Finished chunks are never reused:
the run deletes CACHE/sweep_chunks first (use a scratch --cache-dir).

    PYTHONPATH=. python scripts/profile_sweep.py --out OUT --cache-dir CACHE
"""

from __future__ import annotations

import argparse
import os
import pathlib
import shutil
import time

import jax
from profile_stages import Clock, synthetic_inputs

ROOT = pathlib.Path(__file__).resolve().parents[1]


def sweep_config(args):
    """The paper config's sweep stage at scale=full, reduced to args' shape."""
    from mjx_bite.commands import paper
    from mjx_bite.configs_loader import load_config_file

    config = load_config_file(str(ROOT / "configs" / "paper.py"))
    config.scale = "full"
    sweep = paper.resolve(config)["sweep"]
    sweep.num_seeds, sweep.base.horizon = args.num_seeds, args.horizon
    sweep.base.prior.form, sweep.base.prior.strength = "weighted", 40.0
    axes = sweep.axes
    axes.alpha, axes.epsilon, axes.reg = args.alpha, args.epsilon, args.reg
    return sweep


def patch_inputs(args, unseen) -> None:
    """The table env's cached inputs -> the synthetic ones (same at every d)."""
    from mjx_bite import inputs

    built = {}

    def both(dim):
        if dim not in built:
            built[dim] = synthetic_inputs(args.instances, args.seeds, dim, 4, 0, unseen)
        return built[dim]

    inputs.load_or_simulate = lambda sim, cache_dir: both(2048)[0]
    inputs.context_table = lambda featurizer, table, dim, cache_dir: both(dim)[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, required=True)
    parser.add_argument("--cache-dir", type=pathlib.Path, required=True)
    parser.add_argument("--instances", type=int, default=16)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--num-seeds", type=int, default=8)
    parser.add_argument("--horizon", type=int, default=100)
    floats = dict(type=lambda s: tuple(float(v) for v in s.split(",")))
    parser.add_argument("--alpha", default=(0.01, 0.05, 0.5), **floats)
    parser.add_argument("--epsilon", default=(0.0, 0.1, 0.3), **floats)
    parser.add_argument("--reg", default=(1.0, 100.0, 1000.0), **floats)
    args = parser.parse_args()
    from mjx_bite import api, envs, io, sharding, sweep
    from mjx_bite.commands import sweep as command
    from mjx_bite.envs import table as table_env

    io.enable_compilation_cache(str(args.cache_dir))
    shutil.rmtree(args.cache_dir / "sweep_chunks", ignore_errors=True)
    config = sweep_config(args)
    patch_inputs(args, tuple(config.base.env.featurizer.unseen))
    clock = Clock()
    programs = [0]
    jax.monitoring.register_event_duration_secs_listener(
        lambda event, duration, **_: programs.__setitem__(
            0, programs[0] + ("backend_compile" in event)
        )
    )
    clock.wrap(envs, "make", "env and warm start")
    clock.wrap(table_env, "warm_start_prior", "  warm start (prior)")
    clock.wrap(api, "run_grid", "learners (run_grid)")
    clock.wrap(sweep, "auto_chunk_size", "  chunk sizing (compiles)")
    learner_rows = getattr(sweep, "StartCache", None)  # older trees: in the gather
    if learner_rows is not None:
        clock.wrap(learner_rows, "get", "  initial states", block=True)
    clock.wrap(sharding.BatchMesh, "gather", "  wait in gather")
    clock.wrap(api, "run_baselines", "baselines", block=True)
    clock.wrap(api, "summarize_points", "summaries")
    clock.wrap(api, "_write_outputs", "writes and plot")
    io_clock = getattr(io, "io_seconds", lambda: float("nan"))  # nan: older trees
    stage = args.out / "sweep"
    start, io_before, cpu = time.perf_counter(), io_clock(), time.process_time()
    command.run(config, stage, str(args.cache_dir))
    total, cpu = time.perf_counter() - start, time.process_time() - cpu
    s = clock.seconds
    s["file I/O"] = io_clock() - io_before
    for name in ("summary.csv", "summary.md", "curves.npz"):
        shutil.copyfile(stage / name, args.out / name)
    top = ["env and warm start", "learners (run_grid)", "baselines", "summaries"]
    top.append("writes and plot")
    rest = total - sum(s[k] for k in top)
    axes = config.axes
    lines = [
        f"sweep stage (scale=full), d {tuple(axes.dim)}, alpha {tuple(axes.alpha)}, "
        f"epsilon {tuple(axes.epsilon)}, reg {tuple(axes.reg)}, "
        f"{args.num_seeds} seeds, T = {args.horizon}, "
        f"{args.instances} instances per food and background x {args.seeds} seeds",
        "",
        "| part | seconds | share |",
        "|---|---:|---:|",
    ]
    labels = [top[0], "  warm start (prior)", top[1], "  chunk sizing (compiles)"]
    labels += ["  initial states", "  wait in gather", *top[2:], "compile", "file I/O"]
    for label in labels:
        name = f"{label} (all parts)" if label in ("compile", "file I/O") else label
        lines.append(f"| {name} | {s[label]:.1f} | {s[label] / total:.0%} |")
    lines.append(f"| rest | {rest:.1f} | {rest / total:.0%} |")
    lines.append(f"| **total** | **{total:.1f}** | |")
    lines.append(f"\nCPU seconds (all threads): {cpu:.1f}; XLA programs compiled: ")
    lines[-1] += f"{programs[0]}; load average at the end: {os.getloadavg()}"
    text = "\n".join(lines)
    print(text)
    io.atomic_write_text(args.out / "profile_sweep.md", text + "\n")


if __name__ == "__main__":
    main()
