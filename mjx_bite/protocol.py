"""The robot protocol in simulation: unripe banana, ripe banana, carrot, ripe banana.

Reproduces the published robot experiment (Gordon et al., IROS 2020) over a
TableEnv: learners warm-started from uniformly logged attempts on previously
seen foods meet a schedule of unseen foods, many seeds in one vmapped call, and
the recorded actions are reduced to the paper's measures (when tilted-angled
(TA) actions are first tried and then adopted on ripe banana, and whether the
right action is kept on carrot and ripe banana at the end).

References:
  Gordon, Rajan, Srinivasa and Ye, "Adaptive Robot-Assisted Feeding: An Online
  Learning Framework for Acquiring Previously-Unseen Food Items" (IROS 2020).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from mjx_bite import bandits
from mjx_bite.bandits.base import Hyper, Prior
from mjx_bite.constants import ACTION_NAMES, TA_ACTIONS
from mjx_bite.envs.table import (
    TableParams,
    make_schedule,
    make_table_env,
    table_params,
)
from mjx_bite.learner_rows import StartCache
from mjx_bite.sweep import Grid, run_grid

PHASES = (("banana_unripe", 27), ("banana_ripe", 27), ("carrot", 5), ("banana_ripe", 5))
WINDOW = 5  # sliding window of the adoption measure
ADOPT = 4  # TA in >= 4 of 5 (80%)
SUMMARY_COLUMNS = (
    "algorithm", "alpha", "reg", "epsilon", "dim", "num_seeds", "first_ta_median",
    "seeds_ta_last5_ge80", "carrot_optimal_rate", "ripe_final_optimal_rate",
    "first_ta_mean", "ta_adopted_median", "seeds_ta_adopted", "gamma",
)  # fmt: skip


class Learner(NamedTuple):
    """One learner setting of the protocol (reg is shared by all)."""

    algorithm: str  # a name in bandits.ALGORITHMS ("linucb", "egreedy", ...)
    alpha: float = 0.0  # LinUCB width / LinTS scale v (ignored by egreedy)
    epsilon: float = 0.0  # exploration of egreedy (ignored by linucb)
    gamma: float = 1.0  # discount of dlinucb / degreedy (ignored by the others)
    strength: float = float("inf")  # the prior's weight in attempts per arm


LEARNERS = (
    Learner("linucb", alpha=0.05),
    Learner("egreedy", epsilon=0.0),
    Learner("egreedy", epsilon=0.1),
)


class ProtocolRecord(NamedTuple):
    """Recorded runs. G learner settings, S seeds, T attempts."""

    actions: np.ndarray  # [G, S, T] int32 chosen action
    optimal: np.ndarray  # [G, S, T] bool chosen action had the least mean loss
    losses: np.ndarray  # [G, S, T] float32 realised loss


def check_phases(phases: Sequence[tuple[str, int]]) -> tuple[tuple[str, int], ...]:
    """Validates a 4-phase protocol schedule [(food, attempts), ...]."""
    phases = tuple((str(f), int(n)) for f, n in phases)
    if len(phases) != 4:
        raise ValueError(
            "the protocol has 4 phases (unseen food, learning food, check food, "
            f"learning food again); got {len(phases)}: {phases}"
        )
    if min(n for _, n in phases) < 1:
        raise ValueError(f"every phase needs >= 1 attempt, got {phases}")
    if phases[1][1] < WINDOW:
        raise ValueError(f"the learning phase needs >= {WINDOW} attempts: {phases}")
    return phases


def protocol_params(
    features: np.ndarray,
    success: np.ndarray,
    valid: np.ndarray,
    food: np.ndarray,
    food_names: Sequence[str],
    phases: Sequence[tuple[str, int]] = PHASES,
    allowed: np.ndarray | None = None,
    views: np.ndarray | None = None,
) -> TableParams:
    """TableParams of the protocol schedule (no cycling: T = total attempts).

    Args:
      features: [N, d] contexts; success, valid: [N, K, S] outcome table arrays.
      food: [N] int food index of each instance into food_names.
      food_names: names of the table's foods.
      phases: the 4 protocol phases [(food, attempts), ...].
      allowed: [N] bool instances that may be shown (default all).
      views: [N, V, d] contexts of every view (default: features alone).

    Returns:
      TableParams; unknown food names raise ValueError (make_schedule).
    """
    phases = check_phases(phases)
    schedule = make_schedule(np.asarray(food), food_names, phases, allowed)
    return table_params(features, success, valid, schedule, views)


def protocol_inputs(table, ctx, phases, backgrounds) -> tuple:
    """(TableParams, seen [N], allowed [N]) from an OutcomeTable and a ContextTable.

    allowed marks the instances on the schedule's backgrounds.
    """
    n = table.success.shape[0]
    instance = np.asarray(ctx.instance)
    if np.sort(instance).tolist() != list(range(n)):
        raise ValueError(
            f"contexts cover instances {instance.size} rows, not each of the "
            f"table's {n} instances once"
        )
    order = np.argsort(instance)
    features = np.asarray(ctx.features, np.float32)[order]
    seen = np.asarray(ctx.seen, bool)[order]
    allowed = np.isin(np.asarray(ctx.background)[order], backgrounds)
    params = protocol_params(
        features,
        table.success,
        table.valid,
        table.food,
        table.food_names,
        phases,
        allowed,
        views=np.asarray(ctx.views, np.float32)[order],
    )
    return params, seen, allowed


BELIEF_COLUMNS = (
    "food", "action", "prior_success", "true_success", "ucb_width", "prior_rows",
)  # fmt: skip


def prior_beliefs(
    prior: Prior,
    params: TableParams,
    reg: float,
    food: np.ndarray,
    food_names: Sequence[str],
    foods: Sequence[str],
    allowed: np.ndarray | None = None,
) -> list[dict]:
    """What the warm start believes about each phase food before any attempt.

    For every food and action, averaged over the food's allowed instances: the
    success 1 - theta_a.x the prior's ridge estimate predicts (theta_a =
    (reg I + xx_a)^-1 xc_a), the true success (mean over valid seeds), the
    confidence width sqrt(x^T A_a^-1 x) LinUCB multiplies by alpha, and
    1 / (x^T A_a^-1 x): how many attempts at exactly this context the prior
    weighs as, the number of contrary outcomes it takes to move the estimate
    about half-way. Computed in float64.

    Args:
      prior: the warm start (bias feature included: d' = d + 1).
      params: the table env's params (features [N, d], mean_loss [N, K]).
      reg: ridge lambda of the learners.
      food: [N] food index of each instance into food_names.
      food_names: the table's food names.
      foods: foods to report (e.g. the phases').
      allowed: [N] bool instances the schedule may show (default all).

    Returns:
      One dict per (food, action), keys BELIEF_COLUMNS.
    """
    xx = np.asarray(prior.xx, np.float64)
    xc = np.asarray(prior.xc, np.float64)
    num_arms, width = xc.shape
    feats = np.asarray(params.features, np.float64)
    if width == feats.shape[1] + 1:  # the learners' constant-1 bias feature
        feats = np.concatenate([np.ones((feats.shape[0], 1)), feats], axis=1)
    gram = xx + float(reg) * np.eye(width)[None]
    true = 1.0 - np.asarray(params.mean_loss, np.float64)  # [N, K] over valid seeds
    allowed = np.ones(feats.shape[0], bool) if allowed is None else allowed
    picks = [
        (np.asarray(food) == list(food_names).index(name)) & allowed
        for name in dict.fromkeys(foods)
    ]
    # one LU solve per arm for xc and the reported rows only: A^-1 itself
    # ([K, d', d'], several times the flops) is never needed
    x_all = feats[np.any(picks, axis=0)] if picks else feats[:0]
    quad_all = np.empty((x_all.shape[0], num_arms))
    theta = np.empty((num_arms, width))
    for a in range(num_arms):  # K LAPACK solves
        solved = np.linalg.solve(gram[a], np.concatenate([xc[a][:, None], x_all.T], 1))
        theta[a] = solved[:, 0]
        quad_all[:, a] = np.sum(x_all.T * solved[:, 1:], axis=0)  # x^T A^-1 x
    position = np.cumsum(np.any(picks, axis=0)) - 1 if picks else None
    rows = []
    for name, sel in zip(dict.fromkeys(foods), picks, strict=True):
        x = feats[sel]
        quad = quad_all[position[sel]]  # [n, K]
        pred = 1.0 - x @ theta.T
        for a in range(num_arms):
            rows.append(
                dict(
                    food=name,
                    action=ACTION_NAMES[a],
                    prior_success=float(pred[:, a].mean()),
                    true_success=float(true[sel, a].mean()),
                    ucb_width=float(np.sqrt(quad[:, a]).mean()),
                    prior_rows=float((1.0 / quad[:, a]).mean()),
                )
            )
    return rows


def run_protocol(
    params: TableParams,
    dim: int,
    learners: Sequence[Learner],
    reg: float,
    num_seeds: int,
    prior: Prior | None = None,
    base_seed: int = 0,
    memory_budget: int | None = None,
    sampling: str = "pass",
) -> ProtocolRecord:
    """Runs every learner setting for `num_seeds` seeds on the schedule of params.

    Seeds share their keys across settings (common random numbers). One compile per
    algorithm: its settings x seeds form one learner axis, mapped in vmapped chunks.

    Args:
      params: TableParams whose schedule fixes the horizon T = phase_end[-1].
      dim: d.
      learners: G settings.
      reg: ridge lambda of every learner.
      num_seeds: S.
      prior: warm start shared by all learners, or None.
      base_seed: learner keys are fold_in(key(base_seed), seed).
      memory_budget: bytes per chunk (default: half the device memory).
      sampling: how rounds draw a phase's instances (envs.table.make_table_env).

    Returns:
      ProtocolRecord with [G, S, T] arrays.
    """
    horizon = int(params.phase_end[-1])
    for lr in learners:
        if lr.algorithm not in bandits.ALGORITHMS:
            raise ValueError(
                f"unknown algorithm {lr.algorithm!r}; "
                f"choose from {sorted(bandits.ALGORITHMS)}"
            )
        bandits.validate_hyper(lr.alpha, reg, lr.epsilon, lr.gamma, lr.strength)
    if int(num_seeds) < 1:
        raise ValueError(f"num_seeds must be >= 1, got {num_seeds}")
    env = make_table_env(dim, int(params.success.shape[1]), sampling)
    out = [None] * len(learners)
    # the algorithms' warm-started inits are often one program (the pooled
    # LinUCB's and epsilon-greedy's): their K [d', d'] factorisations run once
    starts = StartCache()
    for name in dict.fromkeys(lr.algorithm for lr in learners):
        idx = [g for g, lr in enumerate(learners) if lr.algorithm == name]
        gammas = [learners[g].gamma for g in idx]
        bandit = bandits.make_for_runner(name, env.num_arms, dim, gammas=gammas)
        rows = [(learners[g].alpha, reg, learners[g].epsilon, learners[g].gamma,
                 learners[g].strength) for g in idx]  # fmt: skip
        settings = np.asarray(rows, np.float32)  # [G_a, 5] in Hyper's field order
        hyper = Hyper(*jnp.asarray(np.repeat(settings, num_seeds, axis=0).T))
        seeds = np.tile(np.arange(num_seeds, dtype=np.uint32), len(idx))
        grid = Grid(hyper, seeds, np.zeros(seeds.size, np.int32), ())
        # Python-level chunks (run_grid): lax.map over chunks stalled XLA on CPU.
        metrics = run_grid(
            bandit,
            env,
            params,
            grid,
            horizon,
            checkpoints=(horizon,),
            prior=prior,
            base_seed=base_seed,
            memory_budget=memory_budget,
            progress=False,
            record=True,
            start_cache=starts,
        )
        actions, losses, regret = metrics.actions, metrics.losses, metrics.regret_trace
        # Instantaneous regret is exactly 0 where the arm ties the best mean loss.
        step = np.diff(regret, axis=1, prepend=0.0)
        shape = (len(idx), num_seeds, horizon)
        for j, g in enumerate(idx):
            out[g] = tuple(a.reshape(shape)[j] for a in (actions, step <= 0.0, losses))
    return ProtocolRecord(*(np.stack([o[i] for o in out]) for i in range(3)))


def _first(hit: np.ndarray, never: int) -> np.ndarray:
    """1-based index of the first True along the last axis, `never` if none."""
    return np.where(hit.any(-1), hit.argmax(-1) + 1, never)


def protocol_metrics(
    actions: np.ndarray, optimal: np.ndarray, phases: Sequence[tuple[str, int]]
) -> dict[str, float]:
    """The paper's measures for one learner setting from recorded runs [S, T].

    Attempts are counted from 1 within the learning phase (phase 2, ripe banana).

    Args:
      actions: [S, T] int chosen actions, T = total attempts of the phases.
      optimal: [S, T] bool whether the chosen action was a best expected action.
      phases: the 4 protocol phases.

    Returns:
      first_ta_median / _mean: attempts into the learning phase until the first TA
        (length + 1 if never); ta_adopted_median: the attempt that ends the first
        window of 5 with >= 4 TA (length + 1 if never); seeds_ta_adopted: fraction
        of seeds that reach it; seeds_ta_last5_ge80: fraction of seeds with TA in
        >= 4 of the phase's last 5 attempts; carrot_optimal_rate and
        ripe_final_optimal_rate: optimal-action rates in phases 3 and 4.
    """
    phases = check_phases(phases)
    actions, optimal = np.asarray(actions), np.asarray(optimal, bool)
    ends = np.cumsum([n for _, n in phases])
    if (
        actions.ndim != 2
        or actions.shape[1] != ends[-1]
        or (optimal.shape != actions.shape)
    ):
        raise ValueError(
            f"actions and optimal must both be [S, {ends[-1]}]; got "
            f"{actions.shape}, {optimal.shape}"
        )
    start, length = ends[0], phases[1][1]
    ta = np.isin(actions[:, start : start + length], TA_ACTIONS)  # [S, n]
    first = _first(ta, length + 1)
    counts = np.cumsum(ta, axis=1)
    window = counts[:, WINDOW - 1 :] - np.pad(counts, ((0, 0), (1, 0)))[:, :-WINDOW]
    adopted = _first(window >= ADOPT, length + 1 - (WINDOW - 1)) + WINDOW - 1
    return dict(
        first_ta_median=float(np.median(first)),
        first_ta_mean=float(np.mean(first)),
        ta_adopted_median=float(np.median(adopted)),
        seeds_ta_adopted=float(np.mean(adopted <= length)),
        seeds_ta_last5_ge80=float(np.mean(ta[:, -WINDOW:].sum(1) >= ADOPT)),
        carrot_optimal_rate=float(np.mean(optimal[:, ends[1] : ends[2]])),
        ripe_final_optimal_rate=float(np.mean(optimal[:, ends[2] : ends[3]])),
    )


def summary_rows(
    record: ProtocolRecord,
    learners: Sequence[Learner],
    reg: float,
    dim: int,
    phases: Sequence[tuple[str, int]],
) -> list[dict]:
    """One row per learner setting (SUMMARY_COLUMNS; unused hyperparameters None)."""
    rows = []
    for g, lr in enumerate(learners):
        used = bandits.uses(lr.algorithm)
        row = dict(
            algorithm=lr.algorithm,
            alpha=lr.alpha if "alpha" in used else None,
            reg=float(reg),
            epsilon=lr.epsilon if "epsilon" in used else None,
            gamma=lr.gamma if "gamma" in used else None,
            dim=int(dim),
            num_seeds=int(record.actions.shape[1]),
        )
        row.update(protocol_metrics(record.actions[g], record.optimal[g], phases))
        rows.append({c: row[c] for c in SUMMARY_COLUMNS})
    return rows


def learner_label(lr: Learner) -> str:
    """Short legend label, e.g. 'linucb alpha=0.05' or 'egreedy eps=0.1'."""
    used = bandits.uses(lr.algorithm)
    parts = [lr.algorithm]
    if "alpha" in used:
        parts.append(f"{'v' if lr.algorithm == 'lints' else 'alpha'}={lr.alpha:g}")
    if "epsilon" in used:
        parts.append(f"eps={lr.epsilon:g}")
    if "gamma" in used:
        parts.append(f"gamma={lr.gamma:g}")
    return " ".join(parts)
