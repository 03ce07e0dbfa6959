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
import math
import pathlib
import time

import jax
from ml_collections import ConfigDict

from mjx_bite import specs
from mjx_bite.analysis.report import report
from mjx_bite.io import atomic_write_text, content_hash, io_seconds, write_provenance
from mjx_bite.sharding import from_first_process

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
    specs.sweep_spec(stages["sweep"])  # its env checks axes.dim (inputs.check_dims)
    specs.protocol_spec(stages["protocol"])
    if min(stages["ope"].sizes) < 1 or int(stages["ope"].num_reps) < 1:
        raise ValueError("ope.sizes and ope.num_reps must be positive")


def run(
    config: ConfigDict, out_dir: pathlib.Path | None, cache_dir, gif: bool = False
) -> None:
    """Runs (or reuses) every stage, then writes report.md.

    out_dir None (a process other than the first under --distributed): runs the
    stages the first process runs (they shard over every process's devices) and
    writes nothing; the OPE study, local work on the simulate stage's files, is
    left to the first process.
    """
    from mjx_bite.commands import featurize, protocol, simulate, sweep

    stages = resolve(config)
    validate(stages)
    if out_dir is not None:
        out_dir = pathlib.Path(out_dir)
        write_provenance(out_dir, config)
    runners = dict(
        simulate=lambda cfg, d: simulate.run(cfg, d, cache_dir, gif=gif),
        featurize=lambda cfg, d: featurize.run(cfg, d, cache_dir),
        sweep=lambda cfg, d: sweep.run(cfg, d, cache_dir),
        protocol=lambda cfg, d: protocol.run(cfg, d, cache_dir),
        ope=lambda cfg, d: _run_ope(cfg, d, out_dir / "simulate"),
    )
    digests = {name: content_hash(stages[name].to_dict()) for name in STAGES}
    # What the first process finds finished, every process skips.
    finished = from_first_process(
        [out_dir is not None and _finished(out_dir / n, digests[n]) for n in STAGES]
    )
    timings = {}
    for name, done in zip(STAGES, finished):
        if done:
            print(f"[paper] {name}: finished earlier, reused")
            timings[name] = None
            continue
        if out_dir is None and name == "ope":
            continue
        stage_dir = None if out_dir is None else out_dir / name
        print(f"[paper] {name} ...", flush=True)
        compile_before, io_before = _COMPILE_SECONDS[0], io_seconds()
        start = time.perf_counter()
        runners[name](stages[name], stage_dir)
        timings[name] = time.perf_counter() - start
        if stage_dir is not None:
            profile = stage_profile(
                timings[name],
                _COMPILE_SECONDS[0] - compile_before,
                io_seconds() - io_before,
            )
            profile = dict(hash=digests[name], **profile)
            profile["work"] = stage_work(name, stages[name])
            atomic_write_text(stage_dir / "stage.json", json.dumps(profile))
    if out_dir is not None:
        atomic_write_text(out_dir / "report.md", report(out_dir, stages, timings))
        print(f"[paper] wrote {out_dir}/report.md")


def stage_profile(seconds: float, compile_s: float, io_s: float) -> dict:
    """stage.json's seconds: the stage's, its XLA compiles', its file reads and
    writes' (mjx_bite.io) and the rest, its compute (never below 0)."""
    return dict(
        seconds=seconds,
        compile_seconds=compile_s,
        io_seconds=io_s,
        compute_seconds=max(0.0, seconds - compile_s - io_s),
    )


def _finished(stage_dir: pathlib.Path, digest: str) -> bool:
    """Whether stage_dir holds a finished run of the stage config with `digest`."""
    marker = stage_dir / "stage.json"
    return marker.exists() and json.loads(marker.read_text()).get("hash") == digest


# XLA compile seconds of this process (tracing, lowering and backend compiles),
# from jax.monitoring: a stage's share is the difference across it
_COMPILE_SECONDS = [0.0]
_COMPILE_EVENTS = ("backend_compile", "tracing", "lowering")


def _on_event(event: str, duration: float, **_) -> None:
    if any(name in event for name in _COMPILE_EVENTS):
        _COMPILE_SECONDS[0] += duration


jax.monitoring.register_event_duration_secs_listener(_on_event)


def stage_work(name: str, config: ConfigDict) -> dict[str, int]:
    """The work a stage's config asks for (stage.json "work"), from counts alone.

    simulate: rollouts; featurize: crops (one per instance) and widths; sweep and
    protocol: learner-steps (learners x rounds) and the dense learner state's
    bytes at the widest d (K [d', d'] float32 inverses, read every step).
    """
    if name == "simulate":
        rows = len(config.foods) * len(config.backgrounds) * int(config.num_instances)
        return dict(rollouts=rows * 6 * int(config.num_seeds))
    if name == "featurize":
        sim = config.sim
        crops = len(sim.foods) * len(sim.backgrounds) * int(sim.num_instances)
        return dict(crops=crops, widths=len(config.dims))
    if name == "sweep":
        from mjx_bite import bandits

        axes = config.axes
        points = sum(
            math.prod(len(axes[k]) for k in axes if k in bandits.uses(alg))
            for alg in config.algorithms
        )
        learners = points * int(config.num_seeds) * len(axes.dim)
        width = max(axes.dim) + 1
        return dict(
            learner_steps=learners * int(config.base.horizon),
            state_bytes_per_step=6 * width * (width + 1) * 4,
        )
    if name == "protocol":
        rounds = sum(int(n) for _, n in config.phases)
        learners = len(config.learners) * int(config.num_seeds)
        width = int(config.dim) + 1
        return dict(
            learner_steps=learners * rounds,
            state_bytes_per_step=6 * width * (width + 1) * 4,
        )
    return {}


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
