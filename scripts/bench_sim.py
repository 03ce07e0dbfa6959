"""Benchmark of the skewer rollouts: rollouts/s and physics steps/s, NaN count.

Runs one compiled jit(vmap(attempt)) per (mode, batch) over randomized
instances of the committed library (every food, background, shape class and
action mixed in one batch), after one untimed warm-up call. With --table it
also times the default CPU outcome table (all foods x 6 actions x 3
backgrounds at --table-instances instances, chunk --table-chunk) including
compile.

CPU:  PYTHONPATH=. python scripts/bench_sim.py --modes fork,arm --batch 64 --table
Controllers at one episode length, and the judging wait's effect:
      PYTHONPATH=. python scripts/bench_sim.py --modes fork --shapes 0 \
          --controllers position,until_touch --episode-time 1.93 --wait-study 4
The wait's coarser steps against full-rate ones (same attempts):
      PYTHONPATH=. python scripts/bench_sim.py --modes "" --batch 256 --stride-study 2,4
GPU:  PYTHONPATH=. python scripts/bench_sim.py --modes fork,arm \
          --batch 8192,32768 --repeats 2 --out bench_h100.md
      (add --backend warp for MJX's Warp implementation; see README)
"""

from __future__ import annotations

import argparse
import itertools
import json
import pathlib
import sys
import time

import jax

from mjx_bite.io import enable_compilation_cache  # noqa: E402

enable_compilation_cache()  # <cache root>/jax, as the CLI

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from configs import foods as foods_config  # noqa: E402
from mjx_bite import outcomes, sim  # noqa: E402
from mjx_bite.io import atomic_write_text, content_hash  # noqa: E402
from mjx_bite.sharding import BatchMesh  # noqa: E402
from mjx_bite.sim import backend as sim_backend  # noqa: E402
from mjx_bite.sim import scene as scene_lib  # noqa: E402
from mjx_bite.sim import skewer  # noqa: E402
from mjx_bite.sim.actions import ACTION_NAMES  # noqa: E402


def random_batch(table, batch: int, seed: int) -> tuple:
    """(instances, actions [B], keys [B]) of B random attempts: food, background
    and action drawn uniformly from the seed."""
    key = jax.random.key(seed)
    rng = np.random.default_rng(seed)
    food = rng.integers(0, len(table.names), batch)
    bg = rng.integers(0, 3, batch)
    inst = sim.sample_instances(jax.random.fold_in(key, 0), table, food, bg)
    act = jnp.asarray(rng.integers(0, 6, batch), jnp.int32)
    return inst, act, jax.random.split(jax.random.fold_in(key, 1), batch)


def sim_params(controller: str, episode_time: float | None = None):
    """SimParams of a controller name (until_touch: the 2019 defaults)."""
    ctrl = sim.controller.make_controller(controller)
    return skewer.SimParams(
        backgrounds=scene_lib.background_arrays(),
        controller=ctrl,
        episode_time=episode_time,
    )


def shape_foods(shape: int = -1) -> tuple:
    """(food table, scene shape classes): every food, or one class's (shape >= 0)."""
    library = sim.make_library(foods_config.FOODS)
    if shape >= 0:
        library = {
            k: v for k, v in library.items() if sim.foods.SHAPES.index(v.shape) == shape
        }
    return sim.food_table(library), (0, 1, 2) if shape < 0 else (shape,)


def bench_one(
    mode: str,
    batch: int,
    repeats: int,
    iterations: int,
    seed: int,
    shape: int = -1,
    controller: str = "position",
    episode_time: float | None = None,
    backend: str = "jax",
) -> dict:
    """Times one (mode, batch) configuration (shape >= 0: single-class scene)."""
    table, shapes = shape_foods(shape)
    spec = sim.SceneSpec(
        mode=mode, iterations=iterations, shapes=shapes, backend=backend
    )
    scn = sim.make_scene(spec, max_worlds=batch)
    params = sim_params(controller, episode_time)
    attempt = skewer.make_attempt(scn, params, food_names=table.names)
    runner = outcomes.make_runner(attempt)
    inst, act, keys = random_batch(table, batch, seed)
    t0 = time.perf_counter()
    compiled = runner.lower(keys, inst, act).compile()
    compile_s = time.perf_counter() - t0
    jax.block_until_ready(compiled(keys, inst, act))  # warm-up
    times, nan = [], 0
    for r in range(repeats):
        keys = jax.random.split(jax.random.fold_in(jax.random.key(seed), 2 + r), batch)
        t0 = time.perf_counter()
        out = jax.block_until_ready(compiled(keys, inst, act))
        times.append(time.perf_counter() - t0)
        nan += int((~np.asarray(out.valid)).sum())
    run_s = float(np.median(times))
    steps = skewer.steps_per_attempt(spec.dt, params)
    return dict(
        controller=controller,
        steps=steps,
        mode=mode if shape < 0 else f"{mode} ({sim.foods.SHAPES[shape]} only)",
        batch=batch,
        iterations=iterations,
        compile_s=compile_s,
        run_s=run_s,
        rollouts_s=batch / run_s,
        steps_s=batch * steps / run_s,
        nan=nan,
        rollouts=batch * repeats,
    )


def nan_check(
    total: int,
    batch: int,
    mode: str,
    iterations: int,
    seed: int,
    progress: pathlib.Path | None = None,
) -> tuple[int, int, list[str]]:
    """NaN rollouts among `total` randomized attempts (fresh instances per chunk).

    With `progress`, every finished chunk's NaN labels are saved there (json,
    atomic) under a key of everything that determines them (library, scene,
    model revision, seed, batch), so an interrupted check resumes
    at the first unfinished chunk.

    Returns:
      (NaN count, rollouts run, one "food/background/action (chunk c, row r)"
      label per NaN rollout, so that a failing case can be re-run alone).
    """
    library = sim.make_library(foods_config.FOODS)
    table = sim.food_table(library)
    spec = sim.SceneSpec(mode=mode, iterations=iterations)
    # keyed like the outcome-table cache: library, scene and code revision
    run_key = content_hash(
        {
            "library": library,
            "xml": scene_lib.build_xml(spec),
            "revision": skewer.MODEL_REVISION,
            "seed": seed,
            "batch": batch,
        }
    )
    saved = {}
    if progress is not None and progress.exists():
        state = json.loads(progress.read_text())
        saved = state["chunks"] if state.get("key") == run_key else {}
    scn = sim.make_scene(spec)
    params = skewer.SimParams(backgrounds=scene_lib.background_arrays())
    runner = outcomes.make_runner(skewer.make_attempt(scn, params))
    nan, done, cases = 0, 0, []
    for c in range(-(-total // batch)):
        if str(c) in saved:  # finished in an earlier, interrupted run
            cases += saved[str(c)]
            nan += len(saved[str(c)])
            done += batch
            continue
        key = jax.random.fold_in(jax.random.key(seed + 1000), c)
        rng = np.random.default_rng([seed, c])
        food = rng.integers(0, len(table.names), batch)
        background = rng.integers(0, 3, batch)
        inst = sim.sample_instances(key, table, food, background)
        act = jnp.asarray(rng.integers(0, 6, batch), jnp.int32)
        keys = jax.random.split(jax.random.fold_in(key, 1), batch)
        out = runner(keys, inst, act)
        bad = np.flatnonzero(~np.asarray(out.valid))
        labels = [
            f"{table.names[food[r]]}/{scene_lib.BACKGROUNDS[background[r]]}/"
            f"{ACTION_NAMES[int(act[r])]} (chunk {c}, row {r})"
            for r in bad
        ]
        cases += labels
        nan += bad.size
        done += batch
        if progress is not None:
            saved[str(c)] = labels
            state = {"key": run_key, "chunks": saved}
            atomic_write_text(progress, json.dumps(state, indent=1) + "\n")
        print(f"NaN check: {nan} NaN in {done} rollouts", flush=True)
    return nan, done, cases


def wait_study(wait: float, batch: int, seed: int, shape: int = -1) -> list[str]:
    """How much of the judging wait changes outcomes (until_touch, fork mode).

    Runs `batch` random attempts with a `wait`-second wait and reads, at every
    haptic sample after the lift, whether the attempt would be judged a
    success then; reports the share of attempts whose outcome differs from
    the one at the end of the full wait, per wait length.
    """
    table, shapes = shape_foods(shape)
    scn = sim.make_scene(sim.SceneSpec(shapes=shapes))
    ctrl = sim.controller.make_controller("until_touch", {"wait": float(wait)})
    params = skewer.SimParams(
        backgrounds=scene_lib.background_arrays(), controller=ctrl
    )
    run = jax.jit(
        jax.vmap(skewer.make_attempt(scn, params, True, food_names=table.names))
    )
    inst, act, keys = random_batch(table, batch, seed + 500)
    t0 = time.perf_counter()
    out, trace = jax.device_get(run(keys, inst, act))
    wall = time.perf_counter() - t0
    held = np.asarray(trace.held)  # [B, NUM_HAPTIC]
    total = skewer.episode_length(params)
    sample_t = total / skewer.NUM_HAPTIC * np.arange(1, skewer.NUM_HAPTIC + 1)
    # the lift of the slowest attempt (longest insertion) ends here
    lift_end = total - ctrl.wait
    lines = [
        "",
        f"## Judging wait (until_touch, {batch} random attempts, wait {wait} s, "
        f"episode {total:.2f} s, {wall:.0f} s incl. compile; NaN "
        f"{int((~out.valid).sum())})",
        "",
        "| wait after the slowest lift (s) | outcomes differing from the full wait |",
        "|---|---|",
    ]
    for i in np.flatnonzero(sample_t >= lift_end - 1e-9)[::4].tolist() + [
        skewer.NUM_HAPTIC - 1
    ]:
        diff = np.mean(held[:, i] != out.success)
        lines.append(f"| {sample_t[i] - lift_end:.2f} | {diff:.3f} |")
    lines.append(f"\nsuccess at the end of the full wait: {out.success.mean():.3f}")
    return lines


def stride_study(
    strides: list[int], batch: int, seed: int, shape: int = -1
) -> list[str]:
    """What a coarser judging wait changes (until_touch, its defaults, fork mode).

    Runs the same `batch` random attempts with the wait's physics steps at
    each stride (controller.Controller.wait_stride; 1 = every step at dt) and
    reports, per stride, the steps an attempt takes, the time of a warm call,
    and the share of outcomes that differ from stride 1's.
    """
    table, shapes = shape_foods(shape)
    scn = sim.make_scene(sim.SceneSpec(shapes=shapes))
    inst, act, keys = random_batch(table, batch, seed + 700)
    rows, base = [], None
    for stride in [1, *[k for k in strides if k != 1]]:
        ctrl = sim.controller.make_controller("until_touch", {"wait_stride": stride})
        params = sim_params("until_touch")._replace(controller=ctrl)
        run = jax.jit(
            jax.vmap(skewer.make_attempt(scn, params, food_names=table.names))
        )
        compiled = run.lower(keys, inst, act).compile()
        jax.block_until_ready(compiled(keys, inst, act))  # warm-up
        t0 = time.perf_counter()
        out = jax.device_get(compiled(keys, inst, act))
        wall = time.perf_counter() - t0
        steps = skewer.steps_per_attempt(scn.spec.dt, params)
        base = out.success if base is None else base
        differ = out.success != base
        rows.append(
            f"| {stride} | {steps} | {wall:.2f} | {batch / wall:.1f} | "
            f"{differ.mean():.4f} ({int(differ.sum())}/{batch}) | "
            f"{out.success.mean():.3f} | {int((~out.valid).sum())} |"
        )
        print(rows[-1], flush=True)
    return [
        "",
        f"## The judging wait's stride (until_touch defaults, {batch} random attempts, "
        f"fork mode; same attempts and noise at every stride)",
        "",
        "| wait stride | steps per attempt | run s | rollouts/s | outcomes differing "
        "from stride 1 | success | NaN |",
        "|---|---|---|---|---|---|---|",
        *rows,
    ]


def bench_table(instances: int, chunk: int, controller: str = "position") -> dict:
    """Times the default CPU table (all foods x 6 actions x 3 backgrounds)."""
    library = sim.make_library(foods_config.FOODS)
    spec = outcomes.TableSpec(
        scene=sim.SceneSpec(),
        foods=tuple(library),
        num_instances=instances,
        num_seeds=1,
        split_shapes=True,  # as the default config (configs/sim.py)
    )
    params = sim_params(controller)
    t0 = time.perf_counter()
    table, _, _ = outcomes.build_table(spec, library, params, chunk, cache_dir=None)
    wall = time.perf_counter() - t0
    return dict(
        rollouts=int(table.success.size), wall_s=wall, nan=int((~table.valid).sum())
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", default="fork,arm")
    ap.add_argument("--batch", default="64", help="comma-separated batch sizes")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--iterations", type=int, default=10, help="Newton iterations")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--shapes",
        default="mixed",
        help="'mixed' (one scene, all classes) and/or class ids, e.g. "
        "'mixed,0' adds an ellipsoid-only scene",
    )
    ap.add_argument("--table", action="store_true", help="also time the CPU table")
    ap.add_argument("--table-instances", type=int, default=2)
    ap.add_argument("--table-chunk", type=int, default=128)
    ap.add_argument("--table-controller", default="position")
    ap.add_argument(
        "--nan-rollouts",
        type=int,
        default=0,
        help="also count NaN in this many randomized rollouts (fork mode); "
        "finished chunks are kept in OUT.nan_progress.json and a rerun resumes",
    )
    ap.add_argument(
        "--controllers", default="position",
        help="comma-separated: position, until_touch, iros2020",
    )  # fmt: skip
    ap.add_argument(
        "--episode-time", type=float, default=None,
        help="s, one episode length for every controller (default: each its own)",
    )  # fmt: skip
    ap.add_argument(
        "--wait-study", type=float, default=0.0,
        help="also measure how much of a judging wait this long changes outcomes",
    )  # fmt: skip
    ap.add_argument(
        "--stride-study", default="",
        help="comma-separated wait strides to compare with stride 1 (e.g. 2,4)",
    )  # fmt: skip
    ap.add_argument(
        "--backend", default="jax", choices=sim_backend.BACKENDS,
        help="physics backend of the timed rollouts (warp: pip install -e .[warp])",
    )  # fmt: skip
    ap.add_argument("--out", default="bench_sim.md")
    args = ap.parse_args()
    try:  # before any compile
        sim_backend.check_backend(args.backend)
    except ValueError as err:
        ap.error(str(err))
    try:  # before any compile: a bad stride would fail after stride 1's run
        strides = [int(k) for k in filter(None, args.stride_study.split(","))]
        for k in strides:
            sim.controller.make_controller("until_touch", {"wait_stride": k})
    except ValueError as err:
        ap.error(f"--stride-study {args.stride_study!r}: {err}")
    batches = [int(b) for b in args.batch.split(",")]
    cap = outcomes.device_chunk_size(max(batches), BatchMesh(jax.devices()[:1]))
    if max(batches) > cap:  # before any compile: it would hang, not fail
        ap.error(
            f"--batch {max(batches)} on a CPU: XLA's CPU runtime stalls with this "
            f"model at 512+ rollouts per call; use --batch <= {cap}"
        )
    device = jax.devices()[0].device_kind
    lines = [
        f"# bench_sim on {device} ({jax.device_count()} device(s)), "
        f"{args.backend} physics backend",
        "",
        "| controller | mode | batch | iters | steps | compile s | run s | "
        "rollouts/s | steps/s | NaN |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for mode in filter(None, args.modes.split(",")):  # --modes "" skips timing
        for batch in batches:
            for sh, ctrl in itertools.product(
                args.shapes.split(","), args.controllers.split(",")
            ):
                shape = -1 if sh == "mixed" else int(sh)
                r = bench_one(
                    mode, batch, args.repeats, args.iterations, args.seed, shape,
                    ctrl, args.episode_time, args.backend,
                )  # fmt: skip
                lines.append(
                    f"| {r['controller']} | {r['mode']} | {r['batch']} | "
                    f"{r['iterations']} | {r['steps']} | "
                    f"{r['compile_s']:.1f} | {r['run_s']:.2f} | "
                    f"{r['rollouts_s']:.1f} | "
                    f"{r['steps_s']:.0f} | {r['nan']}/{r['rollouts']} |"
                )
                print(lines[-1], flush=True)
                # Keep finished rows if a later, larger batch is cut off.
                atomic_write_text(args.out, "\n".join(lines) + "\n")
    if args.table:
        t = bench_table(args.table_instances, args.table_chunk, args.table_controller)
        lines += [
            "",
            f"default table ({args.table_controller}): {t['rollouts']} rollouts "
            "(all foods x 6 actions x "
            f"3 backgrounds x {args.table_instances} instances) in {t['wall_s']:.1f} s "
            f"including compile; NaN {t['nan']}",
        ]
        print(lines[-1])
    if args.wait_study:
        sh = args.shapes.split(",")[0]
        lines += wait_study(
            args.wait_study, batches[0], args.seed, -1 if sh == "mixed" else int(sh)
        )
        print("\n".join(lines[-12:]))
        atomic_write_text(args.out, "\n".join(lines) + "\n")
    if args.stride_study:
        sh = args.shapes.split(",")[0]
        lines += stride_study(
            strides, batches[0], args.seed, -1 if sh == "mixed" else int(sh)
        )
        atomic_write_text(args.out, "\n".join(lines) + "\n")
    if args.nan_rollouts:
        batch = int(args.batch.split(",")[0])
        nan, done, cases = nan_check(
            args.nan_rollouts,
            batch,
            "fork",
            args.iterations,
            args.seed,
            progress=pathlib.Path(f"{args.out}.nan_progress.json"),
        )
        lines += [
            "",
            f"NaN check: {nan} NaN in {done} randomized rollouts (fork mode, "
            f"batch {batch}, {args.iterations} iterations)",
        ]
        print(lines[-1])
        lines += [f"- NaN: {case}" for case in cases]
    atomic_write_text(args.out, "\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
