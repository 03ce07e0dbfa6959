"""Float64 NumPy reference of both learners: one learner at a time, Python loops.

This is the yardstick for the JAX learners (tests compare decisions with it) and
the baseline of the benchmark. It follows the same formulas as `linucb.py` and
`egreedy.py`: per-arm inverses A_a^-1 kept with Sherman-Morrison from
A_a = reg * I + xx_a, b_a = xc_a (the warm-start prior), the bias feature
prepended, updates weighted by 1/p for importance-weighted epsilon-greedy, and
ties broken toward the lowest arm index. It differs only in precision (float64)
and in keeping theta = A^-1 b exactly instead of incrementally.

A "published" prior (one with theta0, bandits/prior.py) is followed as the
published code updates it, written out independently of the JAX learners'
shortcut: A_a^-1 starts at I / reg and theta_a at theta0_a; each play of arm a
adds w x x^T and w c x to A_a = reg I + xx_a and b_a = xc_a, then re-solves
theta_a = A_a^-1 b_a and re-inverts A_a^-1 from A_a (`init_published`,
`update_published`). Hyper.strength rescales xx_a, xc_a by n / weight_a here
too, in float64.

Randomness is not drawn here: epsilon-greedy takes, per round, the uniform that
decides whether to explore and the arm it would explore to, so a caller can feed
it the very draws a JAX learner made (or any others).

Python loops over rounds and learners are deliberate: this is the plain
"one learner after another" implementation the vmapped engine is measured against.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mjx_bite.bandits.base import Hyper, Prior

_LEARNERS = ("linucb", "egreedy")


class RefState(NamedTuple):
    """State of one reference learner (float64; arrays are updated in place)."""

    a_inv: np.ndarray  # [K, d', d'] float64 per-arm inverse design matrix
    b: np.ndarray  # [K, d'] float64 per-arm weighted sum of c x (plus the prior's)
    theta: np.ndarray  # [K, d'] float64 A^-1 b, exact for the arms updated so far
    count: np.ndarray  # [K] int64 pulls per arm


class History(NamedTuple):
    """What a reference learner did (closed loop) or would have done (forced)."""

    actions: np.ndarray  # [T] int64 decision of each round
    losses: np.ndarray  # [T] float64 loss fed back (closed loop: of the decision)
    probs: np.ndarray  # [T] float64 probability of that decision
    scores: np.ndarray  # [T, K] float64 scores before the decision (lower is better)


def _check(algorithm: str, num_arms: int, dim: int) -> None:
    if algorithm not in _LEARNERS:
        raise ValueError(f"unknown algorithm {algorithm!r}; choose from {_LEARNERS}")
    if not (isinstance(num_arms, int | np.integer) and num_arms >= 1):
        raise ValueError(f"num_arms must be a positive integer, got {num_arms!r}")
    if not (isinstance(dim, int | np.integer) and dim >= 1):
        raise ValueError(
            f"dim (feature width d) must be a positive integer, got {dim!r}"
        )


def augment(x: np.ndarray, bias: bool) -> np.ndarray:
    """[d] raw context -> [d + bias] float64, with the constant 1 first."""
    x = np.asarray(x, np.float64)
    return np.concatenate([np.ones(1), x]) if bias else x


class PublishedState(NamedTuple):
    """State of one reference learner under a "published" prior (float64)."""

    gram: np.ndarray  # [K, d', d'] A_a = reg I + xx_a + sum of w x x^T
    a_inv: np.ndarray  # [K, d', d'] I / reg until arm a is played, then A_a^-1
    b: np.ndarray  # [K, d'] xc_a + sum of w c x
    theta: np.ndarray  # [K, d'] theta0_a until arm a is played, then A_a^-1 b_a
    count: np.ndarray  # [K] int64 pulls per arm


def _statistics(
    num_arms: int, width: int, hp: Hyper, prior: Prior
) -> tuple[np.ndarray, np.ndarray]:
    """(xx [K, d', d'], xc [K, d']) float64, scaled by strength / weight per arm."""
    xx = np.asarray(prior.xx, np.float64)
    xc = np.array(prior.xc, np.float64)
    if xx.shape != (num_arms, width, width) or xc.shape != (num_arms, width):
        raise ValueError(
            f"prior has shapes xx {xx.shape}, xc {xc.shape}; the learner needs "
            f"xx {(num_arms, width, width)} and xc {(num_arms, width)}"
        )
    strength = float(getattr(hp, "strength", np.inf))
    if np.isinf(strength):
        return xx, xc
    weight = np.asarray(prior.weight, np.float64)
    scale = np.ones(num_arms)
    has_rows = weight > 0
    scale[has_rows] = strength / weight[has_rows]
    return xx * scale[:, None, None], xc * scale[:, None]


def _width_and_reg(dim: int, bias: bool, hp: Hyper) -> tuple[int, float]:
    """(d', reg) of a learner, with reg checked > 0."""
    reg = float(hp.reg)
    if not reg > 0:
        raise ValueError(f"reg must be > 0; got {reg}")
    return dim + int(bias), reg


def init(
    num_arms: int, dim: int, hp: Hyper, prior: Prior | None = None, bias: bool = True
) -> RefState:
    """Initial statistics of one learner.

    Args:
      num_arms: K.
      dim: raw context width d.
      hp: hyperparameters (scalars); reg > 0 is used here.
      prior: warm-start statistics (xx [K, d', d'], xc [K, d']) or None.
      bias: prepend the constant-1 feature.

    Returns:
      RefState.
    """
    width, reg = _width_and_reg(dim, bias, hp)
    eye = np.eye(width)
    if prior is None:
        a_inv = np.broadcast_to(eye / reg, (num_arms, width, width)).copy()
        b = np.zeros((num_arms, width))
    else:
        xx, b = _statistics(num_arms, width, hp, prior)
        a_inv = np.linalg.inv(xx + reg * eye)
        a_inv = 0.5 * (a_inv + np.swapaxes(a_inv, 1, 2))
    theta = np.einsum("kij,kj->ki", a_inv, b)
    return RefState(a_inv, b, theta, np.zeros(num_arms, np.int64))


def init_published(
    num_arms: int, dim: int, hp: Hyper, prior: Prior, bias: bool = True
) -> PublishedState:
    """Initial state under a "published" prior, as the published code sets it.

    Args:
      num_arms, dim, bias: as `init`.
      hp: hyperparameters (scalars): reg > 0, strength.
      prior: Prior with theta0 [K, d'] (and weight [K] for a finite strength).

    Returns:
      PublishedState.
    """
    width, reg = _width_and_reg(dim, bias, hp)
    xx, xc = _statistics(num_arms, width, hp, prior)
    theta0 = np.array(prior.theta0, np.float64)
    if theta0.shape != (num_arms, width):
        raise ValueError(f"theta0 must be {(num_arms, width)}, got {theta0.shape}")
    eye = np.eye(width)
    cold = np.broadcast_to(eye / reg, (num_arms, width, width)).copy()
    return PublishedState(
        reg * eye + xx, cold, xc, theta0, np.zeros(num_arms, np.int64)
    )


def update_published(
    state: PublishedState, x: np.ndarray, action: int, loss: float, weight: float
) -> PublishedState:
    """The published update of arm `action` (in place; returns state).

    A_a += w x x^T and b_a += w c x, then theta_a = solve(A_a, b_a) and A_a^-1 =
    inv(A_a): the first play of an arm brings in its prior statistics.
    """
    state.gram[action] += weight * np.outer(x, x)
    state.b[action] += weight * loss * x
    state.theta[action] = np.linalg.solve(state.gram[action], state.b[action])
    state.a_inv[action] = np.linalg.inv(state.gram[action])
    state.count[action] += 1
    return state


def scores(algorithm: str, state: RefState, x: np.ndarray, hp: Hyper) -> np.ndarray:
    """[K] scores of augmented context x (the learner picks the lowest).

    LinUCB: theta_a.x - alpha * sqrt(x^T A_a^-1 x); epsilon-greedy: theta_a.x.
    """
    mean = state.theta @ x
    if algorithm == "egreedy":
        return mean
    width_sq = np.maximum((state.a_inv @ x) @ x, 0.0)  # [K] x^T A_a^-1 x
    return mean - float(hp.alpha) * np.sqrt(width_sq)


def decide(
    algorithm: str,
    score: np.ndarray,
    hp: Hyper,
    explore_u: float = 1.0,
    explore_arm: int = 0,
) -> tuple[int, float]:
    """Decision and its probability from the scores.

    Args:
      algorithm: "linucb" or "egreedy".
      score: [K] scores.
      hp: hyperparameters (epsilon for egreedy).
      explore_u: uniform in [0, 1); egreedy explores when explore_u < epsilon.
      explore_arm: arm in [0, K) taken when exploring.

    Returns:
      (action, prob).
    """
    greedy = int(np.argmin(score))  # first minimum: lowest index
    if algorithm == "linucb":
        return greedy, 1.0
    num_arms = score.shape[0]
    epsilon = float(hp.epsilon)
    action = int(explore_arm) if explore_u < epsilon else greedy
    uniform = epsilon / num_arms
    return action, (1.0 - epsilon + uniform) if action == greedy else uniform


def update(
    state: RefState,
    x: np.ndarray,
    action: int,
    loss: float,
    weight: float,
) -> RefState:
    """Adds w x x^T to A_action and w c x to b_action (in place; returns state).

    Args:
      state: current state (modified).
      x: [d'] augmented context.
      action: arm.
      loss: observed loss c.
      weight: w (1 for LinUCB and unweighted epsilon-greedy, else 1/p).
    """
    a_inv = state.a_inv[action]
    u = a_inv @ x
    a_inv -= (weight / (1.0 + weight * (x @ u))) * np.outer(u, u)
    state.b[action] += weight * loss * x
    state.theta[action] = a_inv @ state.b[action]
    state.count[action] += 1
    return state


def run(
    algorithm: str,
    contexts: np.ndarray,
    hp: Hyper,
    *,
    loss_table: np.ndarray | None = None,
    forced: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    num_arms: int | None = None,
    prior: Prior | None = None,
    bias: bool = True,
    importance_weighted: bool = True,
    explore_u: np.ndarray | None = None,
    explore_arm: np.ndarray | None = None,
) -> History:
    """Runs one learner over T rounds, closed loop or teacher-forced.

    Closed loop (`loss_table` given): the learner's own decision is played and its
    loss loss_table[t, action] fed back. Teacher-forced (`forced` given): each round
    records the decision the learner would have made, then updates with the given
    (action, loss, prob) instead, e.g. another learner's history.

    Args:
      algorithm: "linucb" or "egreedy".
      contexts: [T, d] raw contexts.
      hp: hyperparameters (Python or NumPy scalars).
      loss_table: [T, K] loss of every arm in each round (closed loop).
      forced: (actions [T] int, losses [T], probs [T]) to update with, in
        History's order (a closed-loop History[:3] fits).
      num_arms: K; required with `forced` (with `loss_table` it is its width).
      prior: optional warm start, as for the JAX learners; one with theta0
        ("published") runs init_published / update_published.
      bias: prepend the constant-1 feature.
      importance_weighted: egreedy weights updates by 1/p (True) or 1.
      explore_u: [T] uniforms for egreedy (default: never explore).
      explore_arm: [T] arms egreedy explores to (default 0).

    Returns:
      History of the T decisions.
    """
    contexts = np.asarray(contexts, np.float64)
    if contexts.ndim != 2:
        raise ValueError(f"contexts must be [T, d], got shape {contexts.shape}")
    horizon, dim = contexts.shape
    if (loss_table is None) == (forced is None):
        raise ValueError("give exactly one of loss_table (closed loop) and forced")
    if loss_table is not None:
        loss_table = np.asarray(loss_table, np.float64)
        if loss_table.ndim != 2 or loss_table.shape[0] != horizon:
            raise ValueError(
                f"loss_table must be [{horizon}, K], got {loss_table.shape}"
            )
        num_arms = loss_table.shape[1]
    else:
        forced = tuple(np.asarray(v) for v in forced)
        if any(v.shape != (horizon,) for v in forced):
            raise ValueError(f"forced actions, losses, probs must each be [{horizon}]")
        if num_arms is None:
            raise ValueError("num_arms is required with forced")
    _check(algorithm, num_arms, dim)
    u_all = np.ones(horizon) if explore_u is None else np.asarray(explore_u, np.float64)
    arm_all = np.zeros(horizon, np.int64) if explore_arm is None else explore_arm
    published = prior is not None and getattr(prior, "theta0", None) is not None
    if published:
        state = init_published(num_arms, dim, hp, prior, bias)
        learn = update_published
    else:
        state = init(num_arms, dim, hp, prior, bias)
        learn = update
    weighted = algorithm == "egreedy" and importance_weighted
    out = History(
        np.zeros(horizon, np.int64),
        np.zeros(horizon),
        np.zeros(horizon),
        np.zeros((horizon, num_arms)),
    )
    for t in range(horizon):
        x = augment(contexts[t], bias)
        score = scores(algorithm, state, x, hp)
        action, prob = decide(algorithm, score, hp, u_all[t], int(arm_all[t]))
        out.actions[t], out.probs[t], out.scores[t] = action, prob, score
        if forced is None:
            loss = loss_table[t, action]
        else:  # record the decision, learn from the given history
            action, loss, prob = int(forced[0][t]), forced[1][t], float(forced[2][t])
        out.losses[t] = loss
        learn(state, x, action, float(loss), 1.0 / prob if weighted else 1.0)
    return out
