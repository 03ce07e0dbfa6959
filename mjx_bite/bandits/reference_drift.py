"""Float64 NumPy reference of dlinucb, degreedy and lints: direct solves, no inverses.

Written from the papers' formulas, not from the JAX learners: each arm keeps the
Gram matrices themselves, V (weights gamma^(t - s) w) and V~ (weights
gamma^2(t - s) w), and b, discounted every round by the recursion

    V <- gamma V + w x x^T,   V~ <- gamma^2 V~ + w x x^T,   b <- gamma b + w c x

(the played arm adds its observation; every arm is discounted). The regulariser
is replenished every `restore_every` = R rounds by V += reg (1 - gamma^R) I and
V~ += reg (1 - gamma^2R) I, so that it is back at reg after each block; R = 1 is
Russac et al.'s recursion (V <- gamma V + x x^T + (1 - gamma) reg I) exactly.
Scores solve with V each round (np.linalg.solve, float64):

  dlinucb:  theta.x - alpha sqrt(x^T V^-1 V~ V^-1 x)   (theta = V^-1 b)
  degreedy: theta.x (epsilon-greedy on it, importance weights w = 1/p)
  lints:    theta.x + alpha sqrt(x^T V^-1 x) z_a, with the given normal draws z

Randomness is taken, not drawn (explore_u, explore_arm, noise), so a caller can
feed the very draws a JAX learner made.

References:
  Russac, Vernade and Cappe. "Weighted Linear Bandits for Non-Stationary
  Environments", NeurIPS 2019.
  Agrawal and Goyal. "Thompson Sampling for Contextual Bandits with Linear
  Payoffs", ICML 2013.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from mjx_bite.bandits.base import Hyper, Prior
from mjx_bite.bandits.reference import History, augment

LEARNERS = ("dlinucb", "degreedy", "lints")


class DriftState(NamedTuple):
    """Gram matrices of one learner (float64; updated in place)."""

    gram: np.ndarray  # [K, d', d'] V
    gram_sq: np.ndarray  # [K, d', d'] V~ (squared discount weights)
    b: np.ndarray  # [K, d']


def init(num_arms: int, width: int, reg: float, prior: Prior | None) -> DriftState:
    """V = V~ = reg I + xx, b = xc (the prior's rows weigh 1 at t = 0)."""
    gram = np.broadcast_to(reg * np.eye(width), (num_arms, width, width)).copy()
    b = np.zeros((num_arms, width))
    if prior is not None:
        gram += np.asarray(prior.xx, np.float64)
        b += np.asarray(prior.xc, np.float64)
    return DriftState(gram, gram.copy(), b)


def scores(
    algorithm: str, state: DriftState, x: np.ndarray, hp: Hyper, z: np.ndarray
) -> np.ndarray:
    """[K] scores of augmented context x (the learner picks the lowest)."""
    num_arms = state.b.shape[0]
    out = np.zeros(num_arms)
    for a in range(num_arms):
        theta = np.linalg.solve(state.gram[a], state.b[a])
        v_inv_x = np.linalg.solve(state.gram[a], x)
        out[a] = theta @ x
        if algorithm == "dlinucb":
            width_sq = max(v_inv_x @ state.gram_sq[a] @ v_inv_x, 0.0)
            out[a] -= float(hp.alpha) * np.sqrt(width_sq)
        elif algorithm == "lints":
            out[a] += float(hp.alpha) * np.sqrt(max(x @ v_inv_x, 0.0)) * z[a]
    return out


def update(
    state: DriftState, x: np.ndarray, action: int, loss: float, weight: float, gamma
) -> None:
    """One round: every arm discounted, the played one adds w x x^T and w c x."""
    gamma = float(gamma)
    state.gram[:] *= gamma
    state.gram_sq[:] *= gamma * gamma
    state.b[:] *= gamma
    state.gram[action] += weight * np.outer(x, x)
    state.gram_sq[action] += weight * np.outer(x, x)
    state.b[action] += weight * loss * x


def replenish(state: DriftState, reg: float, gamma, rounds: int) -> None:
    """Brings the discounted regulariser back to reg after `rounds` rounds."""
    eye = np.eye(state.b.shape[1])
    gamma = float(gamma)
    state.gram[:] += reg * (1.0 - gamma**rounds) * eye
    state.gram_sq[:] += reg * (1.0 - gamma ** (2 * rounds)) * eye


def run(
    algorithm: str,
    contexts: np.ndarray,
    hp: Hyper,
    *,
    num_arms: int,
    loss_table: np.ndarray | None = None,
    forced: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    prior: Prior | None = None,
    bias: bool = True,
    importance_weighted: bool = True,
    restore_every: int = 64,
    explore_u: np.ndarray | None = None,
    explore_arm: np.ndarray | None = None,
    noise: np.ndarray | None = None,
) -> History:
    """Runs one learner over T rounds, closed loop (`loss_table`) or forced.

    Args:
      algorithm: one of LEARNERS.
      contexts: [T, d] raw contexts.
      hp: hyperparameters (alpha, reg, epsilon, gamma as Python or NumPy scalars).
      num_arms: K.
      loss_table: [T, K] losses of every arm (closed loop).
      forced: (actions [T], losses [T], probs [T]) to learn from instead.
      prior: warm start (xx [K, d', d'], xc [K, d']) or None.
      bias: prepend the constant-1 feature.
      importance_weighted: degreedy weights by 1/p (True) or 1.
      restore_every: R, rounds between replenishments of the regulariser.
      explore_u, explore_arm: [T] degreedy's draws (default: never explore).
      noise: [T, K] lints's standard normal draws (default 0: greedy).

    Returns:
      History of the T decisions (probs: 1 for dlinucb; lints's prob is not
      computed here and reads NaN).
    """
    if algorithm not in LEARNERS:
        raise ValueError(f"unknown algorithm {algorithm!r}; choose from {LEARNERS}")
    if (loss_table is None) == (forced is None):
        raise ValueError("give exactly one of loss_table (closed loop) and forced")
    contexts = np.asarray(contexts, np.float64)
    horizon, dim = contexts.shape
    reg = float(hp.reg)
    state = init(num_arms, dim + int(bias), reg, prior)
    u_all = np.ones(horizon) if explore_u is None else np.asarray(explore_u)
    arm_all = np.zeros(horizon, int) if explore_arm is None else explore_arm
    z_all = np.zeros((horizon, num_arms)) if noise is None else np.asarray(noise)
    out = History(
        np.zeros(horizon, np.int64),
        np.zeros(horizon),
        np.zeros(horizon),
        np.zeros((horizon, num_arms)),
    )
    epsilon = float(hp.epsilon)
    for t in range(horizon):
        x = augment(contexts[t], bias)
        score = scores(algorithm, state, x, hp, z_all[t])
        greedy = int(np.argmin(score))  # first minimum: lowest index
        action, prob = greedy, 1.0
        if algorithm == "degreedy":
            action = int(arm_all[t]) if u_all[t] < epsilon else greedy
            uniform = epsilon / num_arms
            prob = 1.0 - epsilon + uniform if action == greedy else uniform
        elif algorithm == "lints":
            prob = np.nan
        out.actions[t], out.probs[t], out.scores[t] = action, prob, score
        if forced is None:
            loss = float(loss_table[t, action])
        else:
            action, loss = int(forced[0][t]), float(forced[1][t])
            prob = float(forced[2][t])
        out.losses[t] = loss
        weighted = algorithm == "degreedy" and importance_weighted
        update(state, x, action, loss, 1.0 / prob if weighted else 1.0, hp.gamma)
        if (t + 1) % restore_every == 0:
            replenish(state, reg, hp.gamma, restore_every)
    return out
