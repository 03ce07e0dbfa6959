"""The robot protocol's frontier: prior form x strength x learner, with 95% CIs.

Every setting runs the protocol's schedule for the same seeds (common random
numbers). A prior form is structural (its statistics differ), so each form is one
`protocol.run_protocol` call; strengths and learner hyperparameters are values of
one learner axis inside it (Hyper.strength, vmapped), compiled once per
algorithm. The outputs are what a learner's choice costs: the rate at which it
keeps the right action for carrot against the share of seeds that adopt TA on
ripe banana, and how soon it first tries TA.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import numpy as np

from mjx_bite import bandits, protocol
from mjx_bite.envs.table import TableParams, warm_start_prior

# What the robot did (Gordon et al. 2020): LinUCB first tried TA within about 7
# ripe-banana attempts and kept the right action for carrot (5/5) and ripe banana.
TARGETS = dict(first_ta_median=10.0, seeds_ta_last5_ge80=0.70, carrot_optimal=0.80)

FRONTIER_COLUMNS = (
    "form", "strength", "algorithm", "alpha", "epsilon", "gamma", "reg", "dim",
    "num_seeds", "first_ta_median", "seeds_ta_last5_ge80", "ta_last5_ci95",
    "carrot_optimal_rate", "carrot_ci95", "ripe_final_optimal_rate",
    "meets_targets",
)  # fmt: skip


class FrontierSetup(NamedTuple):
    """The settings of a frontier (configs/protocol.py `frontier`)."""

    forms: tuple[str, ...]  # prior forms (bandits.PRIOR_FORMS)
    strengths: tuple[float, ...]  # attempts per arm the prior weighs as (inf: built)
    learners: tuple  # protocol.Learner settings (their strength is replaced)
    num_seeds: int


def expand(setup: FrontierSetup, form: str) -> tuple:
    """The protocol.Learner settings of one form: learners x strengths.

    Without a prior ("none") strength means nothing: one setting per learner.
    """
    strengths = (float("inf"),) if form == "none" else setup.strengths
    return tuple(
        lr._replace(strength=float(s)) for lr in setup.learners for s in strengths
    )


def proportion_ci95(p: np.ndarray, n: int) -> np.ndarray:
    """Half-width 1.96 sqrt(p (1 - p) / n) of a share over n independent seeds."""
    p = np.asarray(p, np.float64)
    return 1.96 * np.sqrt(p * (1.0 - p) / max(int(n), 1))


def setting_rows(
    record: protocol.ProtocolRecord,
    learners: Sequence[protocol.Learner],
    form: str,
    reg: float,
    dim: int,
    phases: Sequence[tuple[str, int]],
) -> list[dict]:
    """One FRONTIER_COLUMNS row per setting of a ProtocolRecord ([G, S, T])."""
    ends = np.cumsum([n for _, n in phases])
    rows = []
    for g, lr in enumerate(learners):
        used = bandits.uses(lr.algorithm)
        m = protocol.protocol_metrics(record.actions[g], record.optimal[g], phases)
        seeds = int(record.actions.shape[1])
        carrot = record.optimal[g][:, ends[1] : ends[2]].mean(axis=1)  # [S]
        row = dict(
            form=form,
            strength=None if form == "none" else lr.strength,
            algorithm=lr.algorithm,
            alpha=lr.alpha if "alpha" in used else None,
            epsilon=lr.epsilon if "epsilon" in used else None,
            gamma=lr.gamma if "gamma" in used else None,
            reg=float(reg),
            dim=int(dim),
            num_seeds=seeds,
            first_ta_median=m["first_ta_median"],
            seeds_ta_last5_ge80=m["seeds_ta_last5_ge80"],
            ta_last5_ci95=float(proportion_ci95(m["seeds_ta_last5_ge80"], seeds)),
            carrot_optimal_rate=m["carrot_optimal_rate"],
            carrot_ci95=float(1.96 * carrot.std(ddof=1) / np.sqrt(seeds))
            if seeds > 1
            else float("nan"),
            ripe_final_optimal_rate=m["ripe_final_optimal_rate"],
        )
        row["meets_targets"] = meets_targets(row)
        rows.append(row)
    return rows


def meets_targets(row: dict) -> bool:
    """All three of the robot's figures (TARGETS) at once."""
    return bool(
        row["first_ta_median"] <= TARGETS["first_ta_median"]
        and row["seeds_ta_last5_ge80"] >= TARGETS["seeds_ta_last5_ge80"]
        and row["carrot_optimal_rate"] >= TARGETS["carrot_optimal"]
    )


def run_frontier(
    setup: FrontierSetup,
    params: TableParams,
    seen: np.ndarray,
    food: np.ndarray,
    key: jax.Array,
    *,
    dim: int,
    reg: float,
    phases: Sequence[tuple[str, int]],
    prior_rows: int = 1,
    base_seed: int = 0,
    memory_budget: int | None = None,
    sampling: str = "pass",
) -> list[dict]:
    """Runs every (form, strength, learner) setting; FRONTIER_COLUMNS rows.

    Args:
      setup: forms, strengths, learners and seeds.
      params: the protocol's TableParams (its schedule fixes the horizon).
      seen: [N] bool seen-food instances (the prior's logged attempts).
      food: [N] int food index of every instance.
      key: the warm start's key (every form logs the same attempts).
      dim: d; reg: ridge lambda of every learner; phases: the schedule.
      prior_rows: logged attempts per seen instance.
      base_seed, memory_budget, sampling: as protocol.run_protocol.

    Returns:
      One row per setting, forms in the order given.
    """
    for form in setup.forms:
        if form not in bandits.PRIOR_FORMS:
            raise ValueError(
                f"frontier.forms: unknown {form!r}; choose from {bandits.PRIOR_FORMS}"
            )
    rows = []
    for form in setup.forms:  # structural: one prior (and program) per form
        prior = warm_start_prior(key, params, seen, prior_rows, form=form, food=food)
        learners = expand(setup, form)
        record = protocol.run_protocol(
            params,
            dim,
            learners,
            reg,
            setup.num_seeds,
            prior=prior,
            base_seed=base_seed,
            memory_budget=memory_budget,
            sampling=sampling,
        )
        rows += setting_rows(record, learners, form, reg, dim, phases)
    return rows
