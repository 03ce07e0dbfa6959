"""Fit each food's physical parameters to the real robot outcomes (resumable).

What is fitted, per food and shared by all three backgrounds (the background
effect has to come out of the physics): log tip cutting pressure, log shaft
shear, log lateral bearing, log support coefficient, log damage length, log
plate friction and log strength_spread (how much the strengths vary from one
instance to the next: natural variability, which is what keeps a food's
success rate off 0 and 1); `--params` fits a subset. Shape, size and density
stay at their measured values.
Targets: the real per-background, per-action success rates of
real_skewer_outcomes.csv; for banana_unripe / banana_ripe the paper's robot
figures (VS, TV, TA success at roll 0 on the isolated plate).

With --force-weight w > 0 the insertion force is a second target: the median
peak insertion force of VS (both rolls) on isolated items should lie within a
factor of FORCE_BAND of ROBOT_FORCE (the robot config's per-food list) for the
foods it names; outside the band the squared log distance to it, times w, is
added to the food's loss (other foods: no force term). `--force-measure`
says which force: "cut" (default), the tines' axial cutting resistance
(`peak_axial_force`: what skewering the item takes, the wrist sensor's reading
without the support's push), or "sensor", the peak wrist-sensor force norm.
Under the until-touch controller the two differ: VS pushes 5 cm from the
item's top, so on most items the tips reach the plate and the sensor's peak is
the trip threshold (25 N) plus its overshoot whatever the food; under the
position insertion the plate is not reached and the two nearly agree.
--controller fits under a controller of configs/sim.py (the position
insertion or the robot's until-touch one), and a state refuses to resume
under another.

Search: a separable (diagonal) evolution strategy, one per food, run for all
foods at once. Why this and not full CMA-ES or gradients: the objective is a
rate of binary outcomes (noisy, piecewise constant in the parameters), so
gradients are useless and derivative-free population search is the tool;
every candidate of every food is one slice of ONE vmapped batch of rollouts,
so a generation is a handful of device calls; with 7 parameters per food
and a budget of tens of generations, a diagonal covariance (sep-CMA-style
per-coordinate step sizes) adapts fast enough, and keeps the state tiny and
the code short. Candidates of a generation share instances and noise keys
(common random numbers), so they are ranked on the same draws. Candidate 0
is the current mean (its error is the reported fit); the mean moves to the
weighted recombination of the best half of the other draws; each
coordinate's log step size moves with the mean square of the selected steps
minus 1, which is zero on average when the ranking is pure noise (an earlier
rule without that centring shrank the steps under noise alone).

The state (means, step sizes, best-so-far, generation) is saved after every
generation to STATE (npz, atomic); rerunning the same command resumes from
it, so a run longer than one 10-minute device call is several identical
calls. The search means (the fitted parameters) are written to OUT (json)
and printed as configs/foods.py entries.

GPU (lead):  PYTHONPATH=. python scripts/calibrate.py --generations 30 \
    --population 16 --instances 8 --seeds 1 --chunk 16384 \
    --state calib/state.npz --out calib/foods_fit.json --time-limit 540
CPU smoke:   PYTHONPATH=. python scripts/calibrate.py --foods banana_ripe \
    --generations 1 --population 4 --instances 1 --chunk 64 --state /tmp/s.npz
"""

from __future__ import annotations

import argparse
import functools
import json
import pathlib
import sys
import time

import jax

from mjx_bite.io import enable_compilation_cache  # noqa: E402

enable_compilation_cache()  # <cache root>/jax, as the CLI

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from configs import foods as foods_config  # noqa: E402
from mjx_bite import outcomes, sim  # noqa: E402
from mjx_bite.constants import (  # noqa: E402
    FORCE_BAND,
    PITCHES,
    ROBOT_FORCE,
    paper_figures,
)
from mjx_bite.constants import REAL_OUTCOMES as REAL  # noqa: E402
from mjx_bite.io import atomic_save_npz, atomic_write_text, load_npz  # noqa: E402
from mjx_bite.sim import foods as foods_lib  # noqa: E402
from mjx_bite.sim import scene as scene_lib  # noqa: E402
from mjx_bite.sim import skewer  # noqa: E402

PARAMS = (
    "pen_pressure",
    "shaft_shear",
    "bearing",
    "support",
    "damage_len",
    "friction",
    "strength_spread",
)
BOUNDS = {  # physical ranges of the search (log-space clip)
    "pen_pressure": (5e4, 2e7),
    "shaft_shear": (20.0, 5e4),
    "bearing": (5e3, 2e6),
    "support": (0.05, 6.0),
    "damage_len": (5e-4, 0.1),
    "friction": (0.1, 1.2),
    "strength_spread": (0.1, 1.5),
}
PAPER = paper_figures()  # robot figures: VS, TV, TA success (isolated, roll 0)


def targets(foods: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Target rates and weights [F, 3 backgrounds, 6 actions] (weight 0 = no data)."""
    real = pd.read_csv(REAL)
    rate = np.zeros((len(foods), 3, 6))
    weight = np.zeros((len(foods), 3, 6))
    for i, food in enumerate(foods):
        if food in PAPER:
            for p, r in enumerate(PAPER[food]):
                rate[i, 0, 2 * p], weight[i, 0, 2 * p] = r, 27.0 / 3
            continue
        for row in real[real.food == food].itertuples():
            b = sim.BACKGROUNDS.index(row.background)
            a = 2 * PITCHES.index(row.pitch) + row.roll_deg // 90
            rate[i, b, a], weight[i, b, a] = row.successes / row.trials, row.trials
    return rate, weight


def shape_runner(mode: str, params: skewer.SimParams):
    """runner(shape): compiled rollouts of a single-shape-class scene, made once.

    A scene with one shape class steps 3x faster on CPU than the mixed one, and
    evaluate runs each class's rows by its own program.
    """

    @functools.cache
    def runner(shape: int):
        scn = sim.make_scene(sim.SceneSpec(mode=mode, shapes=(shape,)))
        return outcomes.make_runner(skewer.make_attempt(scn, params))

    return runner


def evaluate(cands, foods, library, args, key, runner, with_force=False):
    """Success rates [F, P, 3, 6] of candidate log-params cands [F, P, D].

    With with_force also the median peak insertion force (args.force_measure)
    of VS on isolated items [F, P] (N): returns (rates, force).
    """
    num_f, num_p, _ = cands.shape
    n = args.instances
    table = sim.food_table({f: library[f] for f in foods})
    f_idx, b_idx = sim.grid_indices(num_f, 3, n)  # shared by every candidate (CRN)
    base = jax.device_get(
        sim.sample_instances(jax.random.fold_in(key, 0), table, f_idx, b_idx)
    )
    nominal = np.log(
        np.array([[getattr(library[f], k) for k in PARAMS] for f in foods])
    )
    ratio = np.exp(cands - nominal[:, None, :])  # [F, P, D]
    per = f_idx.size
    rep = jax.tree.map(
        lambda x: np.repeat(x[None], num_p, 0).reshape((-1,) + x.shape[1:]), base
    )  # [P * per]
    cand_of = np.repeat(np.arange(num_p), per)
    food_of = np.tile(f_idx, num_p)
    r = ratio[food_of, cand_of]  # [P * per, D]
    col = {k: j for j, k in enumerate(PARAMS)}
    spread = table.strength_spread[food_of]
    tine = sim.respread(
        rep.tine,
        table.strengths[food_of],
        spread,
        spread * r[:, col["strength_spread"]],
    )
    tine = tine._replace(
        **{
            k: getattr(tine, k) * r[:, col[k]].astype(np.float32)
            for k in foods_lib.STRENGTHS
        }
    )
    inst = rep._replace(
        tine=tine, friction=rep.friction * r[:, col["friction"]].astype(np.float32)
    )
    inst = jax.tree.map(np.asarray, inst)
    rate = np.zeros((inst.food.shape[0], 6))
    peak = np.zeros((inst.food.shape[0], 2, args.seeds))  # VS0, VS90 per seed

    def one_class(shape):
        """Success rates of the rows of one shape class, by its own program."""
        # noise keys by the row's place in its candidate's block, so that every
        # candidate meets the same execution noise, not only the same instances
        rows = np.flatnonzero(inst.shape == shape)
        sub = jax.tree.map(lambda x: x[rows], inst)
        tab = outcomes.simulate(
            jax.random.fold_in(key, 1), runner(int(shape)), sub, table.names,
            args.seeds, args.chunk, instance_ids=rows % per,
        )  # fmt: skip
        if args.force_measure == "cut":
            force = tab.peak_axial_force[:, :2]
        else:
            force = np.linalg.norm(tab.haptic[:, :2, ..., :3], axis=-1).max(-1)
        return rows, outcomes.success_rate(tab), force  # [rows, 6], [rows, 2, S]

    for rows, r, f in outcomes.map_groups(one_class, np.unique(inst.shape)):
        rate[rows], peak[rows] = r, f
    rate = rate.reshape(num_p, num_f, 3, n, 6).mean(3)  # grid order: food, bg, inst
    rate = np.nan_to_num(np.transpose(rate, (1, 0, 2, 3)), nan=0.0)
    if not with_force:
        return rate
    iso = peak.reshape(num_p, num_f, 3, n * 2 * args.seeds)[:, :, 0]  # isolated
    return rate, np.median(iso, axis=-1).T  # [F, P]


def listed_force(foods) -> np.ndarray:
    """[F] the robot's listed force of each food (N), NaN where it lists none."""
    return np.array([ROBOT_FORCE.get(f, np.nan) for f in foods])


def force_loss(force, foods) -> np.ndarray:
    """[F, P] squared log distance of the VS force outside the FORCE_BAND band."""
    target = listed_force(foods)[:, None]
    dist = np.abs(np.log(np.maximum(force, 1e-3) / target)) - np.log(FORCE_BAND)
    return np.nan_to_num(np.maximum(dist, 0.0) ** 2, nan=0.0)


CUTTING = ("pen_pressure", "shaft_shear")  # the axial cutting force is ~ linear in both


def force_start(mean, foods, library, args, runner, lo, hi) -> np.ndarray:
    """[F, D] log-params: the foods of ROBOT_FORCE with CUTTING scaled so that
    the library's median VS cutting force on isolated items (one evaluation of
    the mean, the run's instances) meets the robot's listed force; why: the
    search's steps of sigma in log space would take many generations to cover
    the factors of 2-25 between the model's forces and the robot's."""
    key = jax.random.key(args.seed + 10_000)  # not a generation's key
    _, force = evaluate(mean[:, None], foods, library, args, key, runner, True)
    target = listed_force(foods)
    ratio = np.where(np.isfinite(target), target / np.maximum(force[:, 0], 1e-3), 1.0)
    cols = np.isin(PARAMS, CUTTING)
    out = mean.copy()
    out[:, cols] = np.clip(mean[:, cols] + np.log(ratio)[:, None], lo[cols], hi[cols])
    for f, r, got in zip(foods, ratio, force[:, 0]):
        if r != 1.0:
            print(f"force start: {f} VS cutting force {got:.2f} N, x{r:.2f}")
    return out


def loss(rates, tgt, weight) -> np.ndarray:
    """Trial-weighted mean squared error [F, P]."""
    w = weight[:, None]
    return (w * (rates - tgt[:, None]) ** 2).sum((2, 3)) / w.sum((2, 3))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--foods", default=",".join(foods_config.FOODS))
    ap.add_argument(
        "--params", default=",".join(PARAMS),
        help="parameters to fit (the others stay at configs/foods.py's values)",
    )  # fmt: skip
    ap.add_argument("--generations", type=int, default=30, help="total, incl. resumed")
    ap.add_argument("--population", type=int, default=16)
    ap.add_argument("--instances", type=int, default=8, help="per food and background")
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--chunk", type=int, default=256)
    ap.add_argument("--sigma", type=float, default=0.5, help="initial log-space step")
    ap.add_argument(
        "--reset-sigma", action="store_true",
        help="on resume, restart the step sizes at --sigma (e.g. after changing "
        "--instances, which changes the evaluation noise)",
    )  # fmt: skip
    ap.add_argument("--mode", default="fork")
    ap.add_argument(
        "--tip-resistance", default="axial", choices=skewer.TIP_RESISTANCE,
        help="model variant to fit under (configs/sim.py tip_resistance)",
    )  # fmt: skip
    ap.add_argument(
        "--controller",
        default="position",
        choices=("position", "until_touch"),
        help="controller to fit under (configs/sim.py controller, its defaults)",
    )
    ap.add_argument(
        "--force-weight",
        type=float,
        default=0.0,
        help="weight of the insertion-force target (0: success rates only)",
    )
    ap.add_argument(
        "--force-measure", default="cut", choices=("cut", "sensor"),
        help="the force target's force: the tines' cutting resistance or the "
        "wrist sensor's norm (see the module docstring)",
    )  # fmt: skip
    ap.add_argument(
        "--force-start", action="store_true",
        help="a new state starts each food of the robot's force list with its "
        "cutting parameters (pen_pressure, shaft_shear) scaled by the ratio of "
        "the listed force to the library's measured one",
    )  # fmt: skip
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--state", default="calib/state.npz")
    ap.add_argument("--out", default="calib/foods_fit.json")
    ap.add_argument("--time-limit", type=float, default=540.0, help="s, then save+exit")
    args = ap.parse_args()
    t_start = time.perf_counter()
    foods = args.foods.split(",")
    library = sim.make_library(foods_config.FOODS)
    unknown = [f for f in foods if f not in library]
    if unknown or args.population < 2:
        raise ValueError(f"unknown foods {unknown} or population < 2")
    fit = args.params.split(",")
    if not fit or set(fit) - set(PARAMS):
        raise ValueError(f"--params {args.params!r}: choose from {PARAMS}")
    fitted_cols = np.isin(PARAMS, fit)  # [D]
    tgt, weight = targets(foods)
    lo = np.log([BOUNDS[k][0] for k in PARAMS])
    hi = np.log([BOUNDS[k][1] for k in PARAMS])
    state_path = pathlib.Path(args.state)
    if state_path.exists():
        s = load_npz(state_path)
        if list(s["foods"]) != foods:
            raise ValueError(
                f"{state_path} was made for other foods: {list(s['foods'])}"
            )
        saved = list(s["params"]) if "params" in s else list(PARAMS[:6])
        if saved != fit or s["mean"].shape[1] != len(PARAMS):
            raise ValueError(
                f"{state_path} fitted {saved} of another parameter set; "
                f"start a new --state for --params {args.params}"
            )
        mean, sigma, best, best_loss, mean_loss, gen = (
            s["mean"],
            s["sigma"],
            s["best"],
            s["best_loss"],
            s["mean_loss"],
            int(s["generation"]),
        )
        saved_tip = str(s["tip_resistance"]) if "tip_resistance" in s else "axial"
        if saved_tip != args.tip_resistance:
            raise ValueError(
                f"{state_path} was fitted with --tip-resistance {saved_tip}; "
                f"start a new --state for {args.tip_resistance}"
            )
        saved_ctrl = str(s["controller"]) if "controller" in s else "position"
        if saved_ctrl != args.controller:
            raise ValueError(
                f"{state_path} was fitted with --controller {saved_ctrl}; "
                f"start a new --state for {args.controller}"
            )
        saved_force = str(s["force_measure"]) if "force_measure" in s else "sensor"
        if saved_force != args.force_measure and args.force_weight > 0:
            raise ValueError(
                f"{state_path} was fitted with --force-measure {saved_force}; "
                f"start a new --state for {args.force_measure}"
            )
        if args.reset_sigma:
            sigma = np.full_like(mean, args.sigma)
        print(f"resumed {state_path} at generation {gen}")
    else:
        mean = np.log([[getattr(library[f], k) for k in PARAMS] for f in foods])
        sigma = np.full_like(mean, args.sigma)
        best, best_loss, gen = mean.copy(), np.full(len(foods), np.inf), 0
        mean_loss = np.full(len(foods), np.inf)
    if args.force_weight < 0:
        raise ValueError(f"--force-weight {args.force_weight} must be >= 0")
    if args.force_start and args.force_measure != "cut":
        raise ValueError("--force-start scales the cutting force: --force-measure cut")
    sim_params = skewer.SimParams(
        backgrounds=scene_lib.background_arrays(),
        tip_resistance=args.tip_resistance,
        controller=sim.controller.make_controller(args.controller),
    )
    runner = shape_runner(args.mode, sim_params)

    if args.force_start and gen == 0:
        mean = force_start(mean, foods, library, args, runner, lo, hi)
    mu = max(1, (args.population - 1) // 2)  # of the population - 1 sampled draws
    w = np.log(mu + 0.5) - np.log(np.arange(1, mu + 1))
    w /= w.sum()
    while gen < args.generations:
        rng = np.random.default_rng([args.seed, gen])
        z = rng.standard_normal((len(foods), args.population, len(PARAMS)))
        z[:, 0] = 0.0  # candidate 0 is the current mean: reported, not selected
        z[:, :, ~fitted_cols] = 0.0
        cands = np.clip(mean[:, None] + sigma[:, None] * z, lo, hi)
        key = jax.random.fold_in(jax.random.key(args.seed), gen)
        rates, force = evaluate(cands, foods, library, args, key, runner, True)
        err = loss(rates, tgt, weight) + args.force_weight * force_loss(force, foods)
        vs_force = force[:, 0]  # of the mean (candidate 0)
        mean_loss = err[:, 0]  # candidate 0 is the mean the update starts from
        order = 1 + np.argsort(err[:, 1:], axis=1)[:, :mu]
        sel = np.take_along_axis(cands, order[..., None], 1)  # [F, mu, D]
        steps = (sel - mean[:, None]) / np.maximum(sigma[:, None], 1e-9)
        mean = np.einsum("m,fmd->fd", w, sel)
        # weighted mean square of the selected steps: 1 in expectation when the
        # ranking is blind (pure noise), so sigma only drifts on real signal:
        # up when the selected steps are long, down when they are short
        spread2 = np.einsum("m,fmd->fd", w, steps**2)
        sigma = np.clip(sigma * np.exp(0.2 * (spread2 - 1.0)), 0.02, 1.5)
        i_best = order[:, 0]
        gen_best = err[np.arange(len(foods)), i_best]
        better = gen_best < best_loss
        best[better] = cands[np.arange(len(foods)), i_best][better]
        best_loss = np.where(better, gen_best, best_loss)
        gen += 1
        atomic_save_npz(
            state_path,
            foods=np.array(foods),
            params=np.array(fit),
            tip_resistance=np.array(args.tip_resistance),
            controller=np.array(args.controller),
            force_measure=np.array(args.force_measure),
            vs_force=vs_force,
            mean=mean,
            sigma=sigma,
            best=best,
            best_loss=best_loss,
            mean_loss=mean_loss,
            generation=np.array(gen),
        )
        print(
            f"generation {gen}: rmse of the means {np.sqrt(mean_loss).mean():.3f}, "
            f"best draws {np.sqrt(best_loss).mean():.3f} "
            f"({time.perf_counter() - t_start:.0f} s)",
            flush=True,
        )
        if time.perf_counter() - t_start > args.time_limit:
            print("time limit reached; rerun the same command to resume")
            break
    # The search mean, not the best single draw: every loss is a rate of binary
    # outcomes, so the lowest one seen is biased low (winner's curse), while the
    # mean is a recombination of many selected candidates.
    fitted = {
        f: {k: float(np.exp(mean[i, j])) for j, k in enumerate(PARAMS)}
        for i, f in enumerate(foods)
    }
    for i, f in enumerate(foods):
        fitted[f]["rmse"] = float(np.sqrt(mean_loss[i]))
    atomic_write_text(
        args.out,
        json.dumps({"generation": gen, "params": fit, "foods": fitted}, indent=2),
    )
    print(f"wrote {args.out}; paste into configs/foods.py:")
    for f, v in fitted.items():
        vals = ", ".join(f"{k}={v[k]:.4g}" for k in fit)
        print(f"  {f}: {vals}  (rmse {v['rmse']:.3f})")


if __name__ == "__main__":
    main()
