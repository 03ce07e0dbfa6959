"""Compiled memory of LinUCB's deferred refresh and of a sweep chunk, plus its speed.

Memory comes from XLA's analysis of the compiled CPU programs (lowered from
shapes, nothing allocated): the refresh alone (state donated) and a whole chunk
(jit(vmap(run)) over L learners, T rounds), each for the in-place per-arm flush
(bandits/deferred.py) and for one batched product of every arm's correction
(`batched_flush` below, kept here only for comparison). Then set vs deferred
learner-steps/s at a small size on this machine, in the same run.

    PYTHONPATH=. python scripts/bench_memory.py --out results/bench
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite import bandits, memory
from mjx_bite import run as runner
from mjx_bite.bandits import deferred
from mjx_bite.envs.synthetic import make_synthetic
from mjx_bite.io import atomic_write_text

K = 6
SHAPES = ((512, 1024), (2048, 256))  # (d, L)


def batched_flush(a_inv, pending):
    """One [K, d', d'] product of all corrections, then a_inv - it (the old form)."""
    scales = deferred._arm_scales(pending, a_inv.shape[0])
    hi = jax.lax.Precision.HIGHEST
    corr = jnp.einsum("mk,mi,mj->kij", scales, pending.u, pending.u, precision=hi)
    return a_inv - corr, deferred.empty(*pending.u.shape)


def with_flush(flush, fn):
    """Runs fn() with deferred.flush replaced (fn traces: lowering reads it)."""
    original = deferred.flush
    deferred.flush = flush
    try:
        return fn()
    finally:
        deferred.flush = original


def memory_row(dim: int, num: int, steps: int, flush) -> list[float]:
    bandit = bandits.make_for_runner("linucb", K, dim, update_form="deferred")
    state = memory.state_bytes(bandit) * num
    fields = len(bandits.Hyper._fields)
    hyper = bandits.Hyper(*(jax.ShapeDtypeStruct((num,), jnp.float32),) * fields)
    states = jax.eval_shape(jax.vmap(lambda hp: bandit.init(hp)), hyper)
    refresh = jax.jit(jax.vmap(bandit.refresh), donate_argnums=0)
    refresh = with_flush(flush, lambda: refresh.lower(states, hyper).compile())
    env, params = make_synthetic(jax.random.key(0), dim, K, pool_size=64)
    run = runner.make_run(bandit, env, steps, checkpoints=(steps,))
    keys = jax.eval_shape(lambda: jax.random.split(jax.random.key(0), num))
    chunk = jax.jit(jax.vmap(run, in_axes=(None, 0, 0)))
    start = time.perf_counter()
    chunk = with_flush(flush, lambda: chunk.lower(params, hyper, keys).compile())
    seconds = time.perf_counter() - start
    temp = refresh.memory_analysis().temp_size_in_bytes
    peak = memory.compiled_peak_bytes(chunk)
    return [state, temp, temp / state, peak, peak / state, seconds]


def steps_per_second(form: str, dim: int, num: int, steps: int, flush) -> float:
    bandit = bandits.make_for_runner("linucb", K, dim, update_form=form)
    env, params = make_synthetic(jax.random.key(0), dim, K, pool_size=256)
    run = runner.make_run(bandit, env, steps, checkpoints=(steps,))
    hyper = bandits.broadcast_hyper(bandits.Hyper(alpha=0.05, reg=1.0), num)
    keys = jax.random.split(jax.random.key(1), num)
    fn = jax.jit(jax.vmap(run, in_axes=(None, 0, 0)))
    fn = with_flush(flush, lambda: fn.lower(params, hyper, keys).compile())
    jax.block_until_ready(fn(params, hyper, keys))  # warm-up
    times = []
    for _ in range(5):
        tick = time.perf_counter()
        jax.block_until_ready(fn(params, hyper, keys))
        times.append(time.perf_counter() - tick)
    return num * steps / float(np.median(times))


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=64, help="rounds T per chunk")
    p.add_argument("--speed-dim", type=int, default=256, help="d of the speed rows")
    p.add_argument("--speed-learners", type=int, default=64, help="L, speed rows")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("."))
    args = p.parse_args(argv)
    lines = [
        "# Deferred refresh: compiled memory (CPU analysis) and speed",
        "",
        f"- jax {jax.__version__}, {jax.devices()[0].device_kind}, {os.cpu_count()} "
        f"cores, load average {os.getloadavg()[0]:.1f}; "
        f"`scripts/bench_memory.py {' '.join(argv)}`",
        "- refresh temp: temporaries of jit(vmap(refresh)), state donated; chunk "
        f"peak: arguments + outputs + temporaries of jit(vmap(run)), T = {args.steps}",
        "",
        "| flush | d | L | state GB | refresh temp GB | temp/state | chunk peak GB "
        "| peak/state | compile s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    flushes = (("per arm, in place", deferred.flush), ("batched", batched_flush))
    for name, flush in flushes:
        for dim, num in SHAPES:
            state, temp, t_ratio, peak, p_ratio, sec = memory_row(
                dim, num, args.steps, flush
            )
            lines.append(
                f"| {name} | {dim} | {num} | {state / 1e9:.2f} | {temp / 1e9:.2f} | "
                f"{t_ratio:.3f} | {peak / 1e9:.2f} | {p_ratio:.3f} | {sec:.1f} |"
            )
            print(lines[-1], flush=True)
    dim, num = args.speed_dim, args.speed_learners
    lines += [
        "",
        f"LinUCB learner-steps/s, d = {dim}, L = {num}, T = {args.steps} "
        "(median of 5 calls after a warm-up, compile excluded):",
        "",
        "| update_form | learner-steps/s |",
        "|---|---:|",
    ]
    forms = (("set", deferred.flush), ("deferred", deferred.flush))
    for form, flush in (*forms, ("deferred, batched flush", batched_flush)):
        rate = steps_per_second(form.split(",")[0], dim, num, args.steps, flush)
        lines.append(f"| {form} | {rate:,.0f} |")
        print(lines[-1], flush=True)
    path = args.out / "bench_memory.md"
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, "\n".join(lines) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main(sys.argv[1:])
