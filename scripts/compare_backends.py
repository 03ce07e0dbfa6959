"""Outcome flips between the JAX and Warp physics backends (common random numbers).

Builds the same outcome table twice through outcomes.build_table (the path of
`mjx-bite simulate`), once per backend: the same instances, actions and
execution-noise keys, so every (instance, action, seed) cell is paired. A flip
is a cell whose success differs between the backends (cells where either
rollout produced NaN are counted apart). Prints a table per food and
background, the flip rate per action and each backend's wall time, and writes
them to --out (markdown). Exit status 1 when the flip rate exceeds --target.

CPU (small; Warp compiles its kernels with the host C++ compiler the first time):
  PYTHONPATH=. python scripts/compare_backends.py
GPU (the fidelity scale, every food):
  PYTHONPATH=. python scripts/compare_backends.py --foods all --instances 64 \
      --seeds 4 --chunk 8192 --out compare_backends_gpu.md
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from mjx_bite.io import atomic_write_text, enable_compilation_cache  # noqa: E402

enable_compilation_cache()  # <cache root>/jax, as the CLI

import importlib.util  # noqa: E402

from mjx_bite import outcomes, specs  # noqa: E402
from mjx_bite.sim.actions import ACTION_NAMES  # noqa: E402

DEFAULT_FOODS = "banana_ripe,carrot,apple,strawberry"  # ellipsoid, capsule, box


def sim_config(args):
    """configs/sim.py with this comparison's foods, counts and chunk."""
    path = pathlib.Path(__file__).resolve().parents[1] / "configs" / "sim.py"
    spec = importlib.util.spec_from_file_location("mjx_bite_configs_sim", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    cfg = mod.get_config()
    if args.foods != "all":
        cfg.foods = tuple(args.foods.split(","))
    cfg.mode = args.mode
    cfg.num_instances = args.instances
    cfg.num_seeds = args.seeds
    cfg.chunk_size = args.chunk
    return cfg


def build(cfg, backend: str, cache_dir):
    """(OutcomeTable, wall seconds) of the config on one backend."""
    cfg = cfg.copy_and_resolve_references()
    cfg.backend = backend
    sim = specs.sim_spec(cfg)  # validates the backend before any compute
    t0 = time.perf_counter()
    table, _, hit = outcomes.build_table(
        sim.table, sim.library, sim.params, sim.chunk_size, cache_dir=cache_dir
    )
    return table, time.perf_counter() - t0, hit, sim.table


def _abs_diff(a, b, mask, scale: float = 1.0) -> tuple[float, float]:
    """(median, max) of |a - b| * scale over the cells of mask."""
    d = np.abs(a - b)[mask] * scale
    return (float(np.median(d)), float(d.max())) if d.size else (0.0, 0.0)


def compare(jax_t, warp_t, spec) -> tuple[list[str], dict]:
    """Markdown rows per (food, background) and the totals."""
    both = jax_t.valid & warp_t.valid  # [N, 6, S]
    flip = both & (jax_t.success != warp_t.success)
    n_bg = len(spec.backgrounds)
    rows = [
        "| food | background | cells | flips | JAX success | Warp success |",
        "|---|---|---:|---:|---:|---:|",
    ]
    per = spec.num_instances
    for f, food in enumerate(spec.foods):
        for b, bg in enumerate(spec.backgrounds):
            sl = slice((f * n_bg + b) * per, (f * n_bg + b + 1) * per)
            ok = both[sl]
            rows.append(
                f"| {food} | {bg} | {int(ok.sum())} | {int(flip[sl].sum())} | "
                f"{jax_t.success[sl][ok].mean():.3f} | "
                f"{warp_t.success[sl][ok].mean():.3f} |"
            )
    per_action = {
        name: float(flip[:, a].sum() / max(1, both[:, a].sum()))
        for a, name in enumerate(ACTION_NAMES)
    }
    totals = dict(
        cells=int(both.sum()),
        flips=int(flip.sum()),
        rate=float(flip.sum() / max(1, both.sum())),
        nan_jax=int((~jax_t.valid).sum()),
        nan_warp=int((~warp_t.valid).sum()),
        per_action=per_action,
        # paired differences of the continuous outcomes (median, max over pairs)
        depth_mm=_abs_diff(jax_t.embedded_depth, warp_t.embedded_depth, both, 1e3),
        force_n=_abs_diff(jax_t.peak_axial_force, warp_t.peak_axial_force, both),
    )
    return rows, totals


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--foods", default=DEFAULT_FOODS, help='names, or "all"')
    parser.add_argument("--mode", default="fork", choices=("fork", "arm"))
    parser.add_argument("--instances", type=int, default=2)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--chunk", type=int, default=64)
    parser.add_argument("--target", type=float, default=0.05)
    parser.add_argument("--cache-dir", type=pathlib.Path, default=None)
    parser.add_argument("--out", type=pathlib.Path, default="compare_backends.md")
    args = parser.parse_args()
    cfg = sim_config(args)
    jax_t, jax_s, jax_hit, spec = build(cfg, "jax", args.cache_dir)
    warp_t, warp_s, warp_hit, _ = build(cfg, "warp", args.cache_dir)
    rows, tot = compare(jax_t, warp_t, spec)
    attempts = jax_t.success.size
    verdict = "ok" if tot["rate"] <= args.target else "FAIL"
    cached = lambda hit: " (cache hit)" if hit else ""  # noqa: E731
    lines = [
        f"# JAX vs Warp physics backend, {args.mode} scene, common random numbers",
        "",
        f"{len(spec.foods)} foods x {len(spec.backgrounds)} backgrounds x "
        f"{spec.num_instances} instances x 6 actions x {spec.num_seeds} seeds = "
        f"{attempts} paired attempts (chunk {args.chunk}).",
        "",
        *rows,
        "",
        "| action | " + " | ".join(ACTION_NAMES) + " |",
        "|---|" + "---:|" * len(ACTION_NAMES),
        "| flip rate | "
        + " | ".join(f"{tot['per_action'][a]:.3f}" for a in ACTION_NAMES)
        + " |",
        "",
        f"flips: {tot['flips']} of {tot['cells']} valid pairs = {tot['rate']:.2%} "
        f"(target <= {args.target:.0%}: {verdict})",
        f"NaN rollouts: JAX {tot['nan_jax']}, Warp {tot['nan_warp']}",
        "|JAX - Warp| over valid pairs (median, max): embedded depth "
        f"{tot['depth_mm'][0]:.3f}, {tot['depth_mm'][1]:.3f} mm; peak axial force "
        f"{tot['force_n'][0]:.3f}, {tot['force_n'][1]:.3f} N",
        f"wall time incl. compile: JAX {jax_s:.1f} s{cached(jax_hit)}, "
        f"Warp {warp_s:.1f} s{cached(warp_hit)}",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    atomic_write_text(args.out, text)
    print(f"wrote {args.out}")
    return 0 if tot["rate"] <= args.target else 1


if __name__ == "__main__":
    sys.exit(main())
