"""Discounted epsilon-greedy: egreedy over ridge statistics discounted by gamma.

The statistics of every arm are discounted by gamma each round as in D-LinUCB
(bandits/discount.py: a frame anchored at the last refresh, one Sherman-Morrison
update of the played arm per round, the regulariser replenished at refresh), and
updates are importance weighted by 1/p as in `egreedy`. theta = W^-1 B is kept
incrementally (it does not change for the arms not played: the discount scales W
and B alike), so `select` reads theta [K, d'] only; a refresh re-derives it, and
a restore after replenishing the regulariser (`discount.shifted_inverse`, about
three [d', d'] products per arm).
At gamma = 1 the learner makes egreedy's decisions exactly.

No pooled form (the replenishment shifts V by a multiple of I, which the
pool-coordinate state cannot represent): sweeps run the dense form.

References:
  Russac, Vernade and Cappe. "Weighted Linear Bandits for Non-Stationary
  Environments", NeurIPS 2019 (the discounted least-squares estimate).
  Gordon et al. "Adaptive Robot-Assisted Feeding: An Online Learning Framework for
  Acquiring Previously-Unseen Food Items", IROS 2020 (importance weights).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from mjx_bite.bandits import discount, egreedy, ridge
from mjx_bite.bandits.base import Bandit, Hyper, Prior, augment


class DEGreedyState(NamedTuple):
    """State of one discounted epsilon-greedy learner (frame of the last refresh)."""

    a_inv: jax.Array  # [K, d', d'] float32 W^-1 (V = gamma^j W)
    b: jax.Array  # [K, d'] float32 B (b = gamma^j B)
    theta: jax.Array  # [K, d'] float32 W^-1 B, kept incrementally
    count: jax.Array  # [K] int32 pulls per arm
    steps: jax.Array  # [] int32 rounds j since the frame's anchor


def make_degreedy(
    num_arms: int,
    dim: int,
    *,
    bias: bool = True,
    importance_weighted: bool = True,
    restore_every: int = discount.DEFAULT_RESTORE_EVERY,
) -> Bandit:
    """Makes a discounted epsilon-greedy learner (reads reg, epsilon and gamma).

    Args:
      num_arms: K.
      dim: raw context width d.
      bias: prepend a constant-1 feature.
      importance_weighted: weight updates by 1/p (True) or 1 (False).
      restore_every: R, the rounds between restores (`Bandit.restore`).

    Returns:
      A Bandit.
    """
    restore_every = discount.check_block_length(restore_every)
    width = dim + int(bias)

    def init(hp: Hyper, prior: Prior | None = None) -> DEGreedyState:
        first, _ = ridge.start(num_arms, width, hp, prior)
        return DEGreedyState(
            **first,  # a_inv, b, theta
            count=jnp.zeros((num_arms,), jnp.int32),
            steps=jnp.zeros((), jnp.int32),
        )

    def select(
        key: jax.Array, state: DEGreedyState, x: jax.Array, hp: Hyper
    ) -> tuple[jax.Array, jax.Array]:
        x = augment(x, bias)
        return egreedy.explore(key, state.theta @ x, hp.epsilon)

    def update(
        state: DEGreedyState,
        x: jax.Array,
        action: jax.Array,
        loss: jax.Array,
        prob: jax.Array,
        hp: Hyper,
    ) -> DEGreedyState:
        x = augment(x, bias)
        frame, steps = discount.round_weight(hp.gamma, state.steps)
        weight = 1.0 / jnp.asarray(prob, jnp.float32) if importance_weighted else 1.0
        weight = jnp.asarray(weight, jnp.float32) * frame
        loss = jnp.asarray(loss, jnp.float32)
        u = state.a_inv[action] @ x
        theta_arm = state.theta[action]
        gain = weight * (loss - theta_arm @ x) / (1.0 + weight * jnp.dot(x, u))
        return DEGreedyState(
            a_inv=ridge.downdate_arm(state.a_inv, action, u, x, weight),
            b=state.b.at[action].add(weight * loss * x),
            theta=state.theta.at[action].set(theta_arm + gain * u),
            count=state.count.at[action].add(1),
            steps=steps,
        )

    def refresh(state: DEGreedyState, hp: Hyper) -> DEGreedyState:
        """Re-derives theta = W^-1 B (the frame stays)."""
        del hp
        return state._replace(theta=jnp.einsum("kij,kj->ki", state.a_inv, state.b))

    def restore(state: DEGreedyState, hp: Hyper) -> DEGreedyState:
        """The frame moved to now and the regulariser replenished; theta again."""
        a_inv, b, _ = discount.reanchor(
            state.a_inv, state.b, hp.gamma, hp.reg, state.steps
        )
        theta = jnp.einsum("kij,kj->ki", a_inv, b)
        return DEGreedyState(a_inv, b, theta, state.count, jnp.zeros_like(state.steps))

    def theta(state: DEGreedyState) -> jax.Array:
        return state.theta

    options = dict(
        bias=bias, importance_weighted=importance_weighted, restore_every=restore_every
    )
    return Bandit(
        "degreedy", num_arms, dim, init, select, update, refresh, theta,
        options=tuple(sorted(options.items())),
        restore=restore, restore_every=restore_every,
    )  # fmt: skip
