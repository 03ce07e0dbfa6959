"""Learner-steps/s of the jitted, vmapped runner vs the float64 NumPy loop reference.

Each cell runs make_run (synthetic bandit, K = 6) as jit(vmap(run)) over L learners
for T rounds, as a sweep does. Compile time is measured apart; timed calls follow a
warm-up call and end with jax.block_until_ready (the median call is reported). The
NumPy reference (mjx_bite.bandits.reference) runs one learner after another.

Refreshes and restores run as the runner schedules them (mjx_bite/round_blocks.py):
a refresh after every block of min(refresh_every, max_refresh_every) rounds (64
for the deferred forms) and, for the discounted learners, a restore instead every
restore_every rounds (bandits.discount.restore_every_for(gamma): 256 at the
table's gamma = 0.98). Every block end inside the call's scan runs except a
restore after the last round, whose result nothing reads (XLA drops it), so
T = 512 (the default) times one restore per 512 rounds, and a call of T = 256 n
rounds n - 1 of them: the rate of a long run lies below the table's (T = 1024
times 3 of its 4).

    PYTHONPATH=. python scripts/bench_bandits.py --out results/bench
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile
import time

import jax

if "--no-compile-cache" not in sys.argv:  # with it, compile s times cold compiles
    from mjx_bite.io import enable_compilation_cache

    enable_compilation_cache()  # <cache root>/jax, as the CLI

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from mjx_bite import bandits, memory, sweep  # noqa: E402
from mjx_bite import run as runner  # noqa: E402
from mjx_bite.bandits import linucb, pooled, reference, reference_drift  # noqa: E402
from mjx_bite.envs.synthetic import make_synthetic  # noqa: E402

K = 6
HYPER = dict(alpha=0.05, reg=1.0, epsilon=0.1, gamma=0.98)
CPU_TARGETS = {32: 3.0, 128: 1.0}  # d -> speedup over NumPy at L = 1024
GPU_TARGETS = {2048: 18_000, 512: 280_000}  # d -> LinUCB learner-steps/s, one H100
RATIO_TARGETS = {"dlinucb": 0.5, "lints": 0.5}  # x LinUCB's rate, same d and L


def parse(argv: list[str]) -> argparse.Namespace:
    cpu = jax.default_backend() == "cpu"
    ints = lambda s: [int(v) for v in s.split(",") if v]  # noqa: E731
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dims", type=ints, default=[32, 128, 512, 2048])
    p.add_argument(
        "--learners", type=ints, help="learner counts L",
        default=[1, 64, 1024] if cpu else [1, 64, 256, 1024, 4096, 16384, 65536],
    )  # fmt: skip
    p.add_argument(
        "--algorithms", default="linucb,egreedy,dlinucb,degreedy,lints",
        help="names (as sweeps make them), linucb:FORM or lints:FORM to time one "
        "of linucb.UPDATE_FORMS (e.g. linucb:set,linucb:deferred for a same-run "
        "A/B), or NAME:pooled for the learner in pool coordinates "
        "(bandits/pooled.py)",
    )  # fmt: skip
    p.add_argument(
        "--pool", type=int, default=1024,
        help="m, distinct contexts of the synthetic bandit (the pooled form's width; "
        "the full-scale sweep's unseen foods have m = 960)",
    )  # fmt: skip
    p.add_argument(
        "--steps",
        type=int,
        default=512,
        help="rounds T (a multiple of 256: T / 256 - 1 restores run)",
    )
    p.add_argument(
        "--budget-gb", type=float,
        help="largest compiled peak to run (GB: arguments, outputs and temporaries "
        "from the program's memory analysis)",
    )  # fmt: skip
    p.add_argument("--min-seconds", type=float, default=1.0, help="timing per cell")
    p.add_argument(
        "--ratio-rounds", type=int, default=3,
        help="CPU: calls per program in the interleaved timing behind the ratio "
        "targets (0: skip it and take the ratios from the table)",
    )  # fmt: skip
    p.add_argument("--ref-seconds", type=float, default=2.0, help="NumPy timing per d")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("."))
    p.add_argument("--no-compile-cache", action="store_true", help="time cold compiles")
    p.add_argument(
        "--warm-start", action="store_true",
        help="time warm-started chunks as sweeps run them (sweep.make_chunk_runner), "
        "each cell twice: every learner building its initial state, and one shared "
        "state per chunk",
    )  # fmt: skip
    args = p.parse_args(argv)
    args.algorithms = args.algorithms.split(",")
    for name in args.algorithms:
        base, _, form = name.partition(":")
        if base not in bandits.ALGORITHMS or (
            form
            and form != "pooled"
            and (base not in ("linucb", "lints") or form not in linucb.UPDATE_FORMS)
        ):
            p.error(
                f"--algorithms: {name!r} is not one of {sorted(bandits.ALGORITHMS)}, "
                f"NAME:pooled, or linucb:FORM / lints:FORM with FORM in "
                f"{linucb.UPDATE_FORMS}"
            )
    if min(args.dims + args.learners + [args.steps, args.pool]) < 1:
        p.error("dims, learners, steps and pool must be positive")
    if args.budget_gb is None:  # accelerators report their memory; CPU: 4 GB
        limit = (jax.devices()[0].memory_stats() or {}).get("bytes_limit")
        args.budget_gb = 0.9 * limit / 1e9 if limit else 4.0
    return args


def cpu_model() -> str:
    for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return f"{line.split(':', 1)[1].strip()} ({os.cpu_count()} cores)"
    return "unknown CPU"


def _median_seconds(call, min_seconds: float) -> float:
    times, start = [], time.perf_counter()
    while len(times) < 3 or time.perf_counter() - start < min_seconds:
        tick = time.perf_counter()
        call()
        times.append(time.perf_counter() - tick)
    return float(np.median(times))


def random_prior(dim: int, rows: int = 300) -> bandits.Prior:
    """A warm start from `rows` uniformly logged random attempts per arm."""
    rng = np.random.default_rng(0)
    contexts = rng.normal(size=(K * rows, dim)) / np.sqrt(dim)
    actions = np.repeat(np.arange(K), rows)
    losses = (rng.uniform(size=K * rows) < 0.5).astype(np.float64)
    return bandits.prior_from_data(contexts, actions, losses, num_arms=K)


def make_learner(name: str, dim: int, pool: int) -> bandits.Bandit:
    """The learner as sweeps make it (LinUCB's update_form "auto"), unless
    linucb:FORM names a write-back, or NAME:pooled its pool-coordinate form."""
    base, _, form = name.partition(":")
    options = {"update_form": form} if form and form != "pooled" else {}
    learner = bandits.make_for_runner(base, K, dim, gammas=(HYPER["gamma"],), **options)
    if form == "pooled":
        learner = pooled.pooled_form_of(learner, pool, even_if_wider=True)
    return learner


def compiled_call(
    learner: bandits.Bandit, num: int, steps: int, init: str = "", pool: int = 1024
):  # fmt: skip
    """(compile seconds, call, compiled peak bytes) of L learners x T rounds.

    learner: from make_learner, over a synthetic bandit of `pool` contexts.
    init "": no warm start (jit(vmap(run))); "own" / "shared": a warm-started
    chunk as sweeps run it, every learner initialising itself or one shared state.
    call() runs the program once and blocks until its results are ready.
    """
    dim = learner.dim
    env, params = make_synthetic(jax.random.key(0), dim, K, pool_size=pool)
    run = runner.make_run(learner, env, steps, checkpoints=(steps,))
    hp = bandits.broadcast_hyper(bandits.Hyper(**HYPER), num)
    prior = random_prior(dim) if init else None
    if learner.takes_index:  # a pooled learner starts from the pool and the prior
        prior = pooled.Pool(params.pool, prior)
    if init:
        run_chunk = sweep.make_chunk_runner(learner, run, 0, init == "shared")
        distinct = bandits.Hyper(*(leaf[:1] for leaf in hp))  # one grid point
        args = (params, hp, jnp.arange(num, dtype=jnp.uint32), prior)
        args += (distinct, jnp.zeros((num,), jnp.int32))
        fn = jax.jit(run_chunk)
    else:
        args = (params, hp, jax.random.split(jax.random.key(1), num), prior)
        fn = jax.jit(jax.vmap(run, in_axes=(None, 0, 0, None)))
    start = time.perf_counter()
    fn = fn.lower(*args).compile()
    compile_s = time.perf_counter() - start
    return (
        compile_s,
        lambda: jax.block_until_ready(fn(*args)),
        memory.compiled_peak_bytes(fn),
    )


def bench_jax(
    learner: bandits.Bandit, num: int, steps: int, min_seconds: float,
    init: str = "", pool: int = 1024, budget: float = float("inf"),
):  # fmt: skip
    """(compile seconds, median seconds per call, peak bytes); see compiled_call.

    A program whose compiled peak exceeds `budget` bytes is not run (None s/call).
    """
    compile_s, call, peak = compiled_call(learner, num, steps, init, pool)
    if peak > budget:
        return compile_s, None, peak
    call()  # warm-up
    return compile_s, _median_seconds(call, min_seconds), peak


def interleaved_ratios(args: argparse.Namespace) -> tuple[list[str], dict]:
    """Rates x LinUCB's with the programs timed in turn (the ratio targets).

    Cells measured one after another see whatever load the machine has at the
    time; here, per (d, L), LinUCB and every learner with a ratio target run
    one call each in turn, `--ratio-rounds` times, and each keeps its fastest
    call, so a load burst costs all of them alike.

    Returns:
      (table lines, {(name, d, L): rate / LinUCB's rate}).
    """
    names = [n for n in args.algorithms if n in RATIO_TARGETS]
    dims = [d for d in args.dims if d in CPU_TARGETS]
    if not names or "linucb" not in args.algorithms or not dims:
        return [], {}
    lines = [
        "",
        f"Interleaved (fastest of {args.ratio_rounds} calls each, taken in turn; "
        "CPU: the process's CPU seconds per call, all its threads, which other "
        "programs' load on a shared machine moves less than wall time):",
        "",
        "| d | L | " + " | ".join(f"{n} s/call" for n in ["linucb", *names])
        + " | " + " | ".join(f"{n} x LinUCB" for n in names)
        + " | " + " | ".join(f"{n} x LinUCB (CPU)" for n in names) + " |",
        "|---:|---:|" + "---:|" * (1 + 3 * len(names)),
    ]  # fmt: skip
    ratios = {}
    for dim in dims:
        for num in args.learners:
            calls = {}
            for name in ["linucb", *names]:
                learner = make_learner(name, dim, args.pool)
                _, call, peak = compiled_call(learner, num, args.steps, "", args.pool)
                if peak <= args.budget_gb * 1e9:
                    call()  # warm-up
                    calls[name] = call
            if "linucb" not in calls:
                continue
            best = {name: float("inf") for name in calls}
            cpu = dict(best)
            for _ in range(args.ratio_rounds):
                for name, call in calls.items():
                    tick, cpu_tick = time.perf_counter(), time.process_time()
                    call()
                    best[name] = min(best[name], time.perf_counter() - tick)
                    cpu[name] = min(cpu[name], time.process_time() - cpu_tick)
            cell = {n: best["linucb"] / best[n] for n in names if n in best}
            ratios.update({(n, dim, num): r for n, r in cell.items()})
            timed = [f"{best[n]:.4f}" if n in best else "" for n in ["linucb", *names]]
            shown = [f"{cell[n]:.2f}" if n in cell else "" for n in names]
            shown += [
                f"{cpu['linucb'] / cpu[n]:.2f}" if n in cpu else "" for n in names
            ]
            lines.append(f"| {dim} | {num} | " + " | ".join(timed + shown) + " |")
            print(lines[-1], flush=True)
    return lines, ratios


def bench_reference(name: str, dim: int, seconds: float) -> float:
    """NumPy learner-steps/s of one learner over a stream sized to ~seconds / 3."""
    rng = np.random.default_rng(0)

    def one(rows: int) -> float:
        contexts = rng.normal(size=(rows, dim)) / np.sqrt(dim)
        table = (rng.uniform(size=(rows, K)) < 0.5).astype(np.float64)
        draws = dict(
            explore_u=rng.uniform(size=rows), explore_arm=rng.integers(0, K, rows)
        )
        hp = bandits.Hyper(**HYPER)
        start = time.perf_counter()
        if name in reference_drift.LEARNERS:  # direct solves, as they are written
            noise = rng.normal(size=(rows, K))
            reference_drift.run(name, contexts, hp, num_arms=K, loss_table=table,
                                noise=noise, **draws)  # fmt: skip
        else:
            reference.run(name, contexts, hp, loss_table=table, **draws)
        return time.perf_counter() - start

    rows = int(np.clip(seconds / 3 / (one(4) / 4), 4, 20_000))
    return rows / float(np.median([one(rows) for _ in range(3)]))


def targets(results: dict, cpu: bool, ratios: dict | None = None) -> list[str]:
    """PASS/MISS lines for the targets this run measured (the ratio targets
    from the interleaved timings where they ran)."""
    out = []
    for (name, dim, num), (rate, ref) in sorted(results.items()):
        if cpu and num == 1024 and dim in CPU_TARGETS:
            ok, goal = rate >= CPU_TARGETS[dim] * ref, f">= {CPU_TARGETS[dim]:g}x NumPy"
            out.append(f"- {name} L={num} d={dim}: {rate / ref:.1f}x ({goal})")
        elif not cpu and name.startswith("linucb") and dim in GPU_TARGETS:
            best = max(
                r for (n, d, _), (r, _) in results.items() if (n, d) == (name, dim)
            )
            if rate != best:
                continue
            ok, goal = rate >= GPU_TARGETS[dim], f">= {GPU_TARGETS[dim]:,}/s"
            out.append(f"- {name} d={dim} (best at L={num}): {rate:,.0f}/s ({goal})")
        else:
            continue
        out[-1] = out[-1].replace("- ", f"- {'PASS' if ok else 'MISS'}: ", 1)
    if ratios:
        for (name, dim, num), ratio in sorted(ratios.items()):
            goal = RATIO_TARGETS[name]
            out.append(
                f"- {'PASS' if ratio >= goal else 'MISS'}: {name} L={num} d={dim}: "
                f"{ratio:.2f}x LinUCB (>= {goal:g}x, interleaved)"
            )
        return ["Targets:", *out]
    for (name, dim, num), (rate, _) in sorted(results.items()):
        goal = RATIO_TARGETS.get(name)
        base = results.get(("linucb", dim, num))
        if cpu and goal and base and dim in CPU_TARGETS:
            ok = rate >= goal * base[0]
            out.append(
                f"- {'PASS' if ok else 'MISS'}: {name} L={num} d={dim}: "
                f"{rate / base[0]:.2f}x LinUCB (>= {goal:g}x, same run)"
            )
    return ["Targets:", *out] if out else []


def main(argv: list[str]) -> None:
    args = parse(argv)
    dev = jax.devices()[0]
    lines = [
        f"# Bandit learner throughput ({dev.platform})",
        "",
        f"- device: {dev.device_kind}; host CPU: {cpu_model()}; jax {jax.__version__}; "
        f"load average at start {os.getloadavg()[0]:.1f}",
        f"- K = {K}, hyper {HYPER}, T = {args.steps} rounds per call, peak budget "
        f"{args.budget_gb:.3g} GB; the runner's refreshes (every 64 rounds in the "
        "deferred forms) and the discounted learners' restores (every "
        f"{bandits.discount.restore_every_for(HYPER['gamma'])} rounds) all run "
        "but a restore after the last round, whose result nothing reads; "
        f"`scripts/bench_bandits.py {' '.join(argv)}`",
        "- learner-steps/s = L * T / (median seconds per call), compile excluded; "
        "NumPy: float64 reference, one learner after another; GB/s (LinUCB): "
        "(K+1)(d+1)^2 * 4 bytes per learner-step, pooled (2 m^2 + 2 K m) * 4 "
        f"(m = {args.pool} pool rows); compile s "
        f"{'without' if args.no_compile_cache else 'with'} the persistent cache",
        "",
        "| algorithm | d | L | state MB | peak MB | compile s | s/call "
        "| learner-steps/s | NumPy steps/s | speedup | GB/s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    results, refs = {}, {}
    inits = ("own", "shared") if args.warm_start else ("",)
    cells = [(name, init) for name in args.algorithms for init in inits]
    for name, init in cells:
        label = f"{name} (warm, {init} init)" if init else name
        for dim in args.dims:
            base = name.partition(":")[0]  # linucb:FORM shares linucb's reference
            if (base, dim) not in refs:
                refs[base, dim] = bench_reference(base, dim, args.ref_seconds)
            ref = refs[base, dim]
            learner = make_learner(name, dim, args.pool)
            # bytes a LinUCB learner-step reads and writes (pooled: m = pool width)
            m = args.pool
            step_bytes = (
                (2 * m * m + 2 * K * m) * 4
                if learner.takes_index
                else ((K + 1) * (dim + 1) ** 2 * 4)
            )
            for num in args.learners:
                state = sweep.state_bytes(learner) * num
                cell = f"| {label} | {dim} | {num} | {state / 1e6:,.1f} |"
                comp, per_call, peak = bench_jax(
                    learner, num, args.steps, args.min_seconds, init, args.pool,
                    budget=args.budget_gb * 1e9,
                )  # fmt: skip
                cell += f" {peak / 1e6:,.1f} |"
                if per_call is None:  # the compiled peak is over the budget
                    lines.append(f"{cell} {comp:.1f} | over budget | | | | |")
                    continue
                rate = num * args.steps / per_call
                results[label, dim, num] = (rate, ref)
                gbs = step_bytes * rate / 1e9
                gbs = f"{gbs:.1f}" if base == "linucb" else ""
                lines.append(
                    f"{cell} {comp:.1f} | {per_call:.4f} | {rate:,.0f} | {ref:,.0f} | "
                    f"{rate / ref:.1f}x | {gbs} |"
                )
                print(lines[-1], flush=True)
                # the table so far, so an interrupted run still leaves its rows
                write(args.out, dev.platform, lines, results)
    ratios = {}
    if dev.platform == "cpu" and args.ratio_rounds > 0 and not args.warm_start:
        more, ratios = interleaved_ratios(args)
        lines += more
    print(write(args.out, dev.platform, lines, results, ratios))
    print(f"wrote {args.out / f'bench_bandits_{dev.platform}.md'}")


def write(
    out: pathlib.Path, platform: str, lines: list[str], results: dict,
    ratios: dict | None = None,
) -> str:  # fmt: skip
    """Writes the table (and target lines) atomically; returns its text."""
    found = targets(results, platform == "cpu", ratios)
    text = "\n".join([*lines, "", *found]) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=out, delete=False) as tmp:
        tmp.write(text)
    os.replace(tmp.name, out / f"bench_bandits_{platform}.md")
    return text


if __name__ == "__main__":
    main(sys.argv[1:])
