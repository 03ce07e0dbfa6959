"""Contextual-bandit learners as pure (init, select, update) functions, by name."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence

import numpy as np

from mjx_bite.bandits import discount
from mjx_bite.bandits.base import Bandit, Hyper, Prior, augment, broadcast_hyper
from mjx_bite.bandits.degreedy import DEGreedyState, make_degreedy
from mjx_bite.bandits.dlinucb import DLinUCBState, make_dlinucb
from mjx_bite.bandits.egreedy import EGreedyState, make_egreedy
from mjx_bite.bandits.lints import make_lints
from mjx_bite.bandits.linucb import LinUCBState, make_linucb
from mjx_bite.bandits.prior import FORMS as PRIOR_FORMS
from mjx_bite.bandits.prior import prior_from_data, scaled_prior

# name -> (factory, hyperparameters the algorithm uses; "strength" where its
# init reads a prior)
ALGORITHMS: dict[str, tuple[Callable[..., Bandit], tuple[str, ...]]] = {
    "linucb": (make_linucb, ("alpha", "reg", "strength")),
    "egreedy": (make_egreedy, ("reg", "epsilon", "strength")),
    "dlinucb": (make_dlinucb, ("alpha", "reg", "gamma", "strength")),
    "degreedy": (make_degreedy, ("reg", "epsilon", "gamma", "strength")),
    # alpha is the posterior scale v
    "lints": (make_lints, ("alpha", "reg", "strength")),
}


def make(name: str, num_arms: int = 6, dim: int = 128, **options) -> Bandit:
    """Makes a registered learner.

    Args:
      name: one of ALGORITHMS ("linucb", "egreedy", "dlinucb", "degreedy",
        "lints").
      num_arms: K >= 1.
      dim: raw context width d >= 1 (the bias feature is added by the learner).
      **options: static options of the factory (bias, refactor, importance_weighted,
        update_form, restore_every).

    Returns:
      A Bandit.
    """
    if name not in ALGORITHMS:
        raise ValueError(
            f"unknown algorithm {name!r}; choose from {sorted(ALGORITHMS)}"
        )
    if not (isinstance(num_arms, int | np.integer) and num_arms >= 1):
        raise ValueError(f"num_arms must be a positive integer, got {num_arms!r}")
    if not (isinstance(dim, int | np.integer) and dim >= 1):
        raise ValueError(
            f"dim (feature width d) must be a positive integer, got {dim!r}"
        )
    return ALGORITHMS[name][0](int(num_arms), int(dim), **options)


def make_for_runner(
    name: str,
    num_arms: int = 6,
    dim: int = 128,
    gammas: Sequence[float] | None = None,
    **options,
) -> Bandit:
    """``make`` for learners that `run.make_run` steps (sweeps, replay, protocol).

    The runner refreshes as often as the learner needs (`Bandit.max_refresh_every`),
    so LinUCB, LinTS and D-LinUCB may use their faster write-back at large d
    (update_form="auto", see linucb.py and dlinucb.py) unless ``options`` choose
    one. degreedy has no such option and runs its plain form. Code that calls
    `update` in its own loop should use ``make``, whose learners need no refresh
    for correctness.

    gammas: the discounts of the learners that will share this program. With
    them, the discounted learners restore every `discount.restore_every_for(
    min(gammas))` rounds unless ``options`` set restore_every (which is then
    checked against them); without them, every DEFAULT_RESTORE_EVERY rounds.
    """
    factory = ALGORITHMS[name][0] if name in ALGORITHMS else None
    takes = inspect.signature(factory).parameters if factory is not None else {}
    if "update_form" in takes:
        options.setdefault("update_form", "auto")
    if "restore_every" in takes and gammas is not None and len(gammas):
        gamma_min = float(min(gammas))
        if "restore_every" in options:
            discount.check_floor(gamma_min, int(options["restore_every"]))
        else:
            options["restore_every"] = discount.restore_every_for(gamma_min)
    return make(name, num_arms, dim, **options)


def uses(name: str) -> tuple[str, ...]:
    """The Hyper fields that algorithm `name` reads."""
    return ALGORITHMS[name][1]


def validate_hyper(
    alpha=0.0, reg=1.0, epsilon=0.0, gamma=1.0, strength=float("inf")
) -> None:
    """Raises ValueError naming the first out-of-range hyperparameter.

    Args:
      alpha: scalar or array, must be finite and >= 0.
      reg: scalar or array, must be finite and > 0.
      epsilon: scalar or array, must lie in [0, 1].
      gamma: scalar or array, must lie in (0, 1].
      strength: scalar or array, must be > 0 (inf allowed, nan not).
    """
    checks = (
        ("alpha", alpha, lambda v: np.isfinite(v) & (v >= 0), ">= 0"),
        ("reg", reg, lambda v: np.isfinite(v) & (v > 0), "> 0"),
        ("epsilon", epsilon, lambda v: (v >= 0) & (v <= 1), "in [0, 1]"),
        ("gamma", gamma, lambda v: (v > 0) & (v <= 1), "in (0, 1]"),
        ("strength", strength, lambda v: v > 0, "> 0 (inf keeps the prior)"),
    )
    for name, value, ok, rule in checks:
        v = np.asarray(value, np.float64)
        if not np.all(ok(v)):
            bad = v[~ok(v)] if v.ndim else v
            raise ValueError(f"{name} must be {rule}; got {np.ravel(bad)[:5].tolist()}")


__all__ = [
    "ALGORITHMS",
    "Bandit",
    "DEGreedyState",
    "DLinUCBState",
    "EGreedyState",
    "Hyper",
    "LinUCBState",
    "Prior",
    "PRIOR_FORMS",
    "augment",
    "broadcast_hyper",
    "make",
    "make_degreedy",
    "make_dlinucb",
    "make_egreedy",
    "make_for_runner",
    "make_linucb",
    "make_lints",
    "prior_from_data",
    "scaled_prior",
    "uses",
    "validate_hyper",
]
