"""Discounted LinUCB (D-LinUCB) in loss form, with the two-matrix confidence width.

argmin_a theta_a.x - alpha * sqrt(x^T V_a^-1 V~_a V_a^-1 x), where

    V_a  = reg_t I + sum_s gamma^(t - s)  x_s x_s^T   (over the rounds arm a played)
    V~_a = reg~_t I + sum_s gamma^2(t - s) x_s x_s^T
    theta_a = V_a^-1 b_a,  b_a = sum_s gamma^(t - s) c_s x_s.

V~ is the Gram matrix with the squared weights; V^-1 V~ V^-1 is the covariance of
the weighted least-squares estimate in Russac et al.'s Theorem 1, and alpha plays
the role of their beta_t (as alpha does for LinUCB). Every arm is discounted every
round, so an arm left alone forgets its data and its width grows back toward
the prior's. At gamma = 1, V~ = V and the learner makes LinUCB's decisions
exactly (the width is then computed as LinUCB computes it, x^T V^-1 x).

How the state is kept (bandits/discount.py): W = V / gamma^j, W~ = V~ / gamma^2j,
B = b / gamma^j in a frame anchored at the last refresh, W^-1 kept with one
Sherman-Morrison update per round for the played arm. The scores are invariant
under the frame's scale: theta = W^-1 B and V^-1 V~ V^-1 = W^-1 W~ W^-1. Cost per
round: `select` reads W^-1 and W~ of every arm (u_a = W_a^-1 x, then u_a.W~_a u_a:
two passes over [K, d', d'] where LinUCB makes one), `update` rewrites W^-1, W
and W~ of one arm. The regulariser decays with the data inside a refresh block
and is replenished at refresh (reg_t in [reg gamma^R, reg], R = restore_every;
R = 1 is the paper's recursion), which re-factorises the K matrices W: O(K d'^3)
per block.

No pooled or deferred form: the replenishment is a shift of V by a multiple of I,
which neither the pool-coordinate state (Z V^-1 Z^T) nor a buffer of rank-1
corrections can represent; `bandits.make_for_runner` and sweeps run the plain
form (what that costs: the write-back of LinUCB's update_form "set", and K
[d', d'] inverses per learner even where a pool is narrower).

References:
  Russac, Vernade and Cappe. "Weighted Linear Bandits for Non-Stationary
  Environments", NeurIPS 2019.
  Li, Chu, Langford, Schapire. "A Contextual-Bandit Approach to Personalized News
  Article Recommendation", WWW 2010.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from mjx_bite.bandits import discount, ridge
from mjx_bite.bandits.base import Bandit, Hyper, Prior, augment
from mjx_bite.bandits.prior import scaled_prior


class DLinUCBState(NamedTuple):
    """State of one D-LinUCB learner in the frame of the last refresh."""

    a_inv: jax.Array  # [K, d', d'] float32 W^-1 (V = gamma^j W)
    b: jax.Array  # [K, d'] float32 B (b = gamma^j B)
    design: jax.Array  # [K, d', d'] float32 W, for the replenishment at refresh
    design_sq: jax.Array  # [K, d', d'] float32 W~ (V~ = gamma^2j W~)
    count: jax.Array  # [K] int32 pulls per arm
    steps: jax.Array  # [] int32 rounds j since the frame's anchor


def make_dlinucb(
    num_arms: int,
    dim: int,
    *,
    bias: bool = True,
    restore_every: int = discount.DEFAULT_RESTORE_EVERY,
) -> Bandit:
    """Makes a D-LinUCB learner (reads alpha, reg and gamma).

    Args:
      num_arms: K.
      dim: raw context width d.
      bias: prepend a constant-1 feature.
      restore_every: R, the most rounds between refreshes (the runner's cap):
        the regulariser is replenished at every refresh.

    Returns:
      A Bandit.
    """
    restore_every = discount.check_restore_every(restore_every)
    width = dim + int(bias)

    def init(hp: Hyper, prior: Prior | None = None) -> DLinUCBState:
        prior = scaled_prior(prior, hp.strength)
        a_inv, b, gram = ridge.initial_statistics(num_arms, width, hp.reg, prior)
        return DLinUCBState(
            a_inv=a_inv,
            b=b,
            design=gram,
            design_sq=gram,  # earlier data weigh 1 in both Gram matrices at t = 0
            count=jnp.zeros((num_arms,), jnp.int32),
            steps=jnp.zeros((), jnp.int32),
        )

    def select(
        key: jax.Array, state: DLinUCBState, x: jax.Array, hp: Hyper
    ) -> tuple[jax.Array, jax.Array]:
        del key  # deterministic
        x = augment(x, bias)
        u = jnp.einsum("kij,j->ki", state.a_inv, x)  # [K, d'] W_a^-1 x
        mean = jnp.einsum("kj,kj->k", state.b, u)
        plain = jnp.einsum("kj,j->k", u, x)  # x^T V^-1 x: the width at gamma = 1
        # u_a . W~_a u_a as two contractions (one pass over W~, then [K, d'])
        two = jnp.einsum("ki,ki->k", u, jnp.einsum("kij,kj->ki", state.design_sq, u))
        gamma = jnp.asarray(hp.gamma, jnp.float32)
        width_sq = jnp.maximum(jnp.where(gamma < 1.0, two, plain), 0.0)
        score = mean - jnp.asarray(hp.alpha, jnp.float32) * jnp.sqrt(width_sq)
        return jnp.argmin(score).astype(jnp.int32), jnp.float32(1.0)

    def update(
        state: DLinUCBState,
        x: jax.Array,
        action: jax.Array,
        loss: jax.Array,
        prob: jax.Array,
        hp: Hyper,
    ) -> DLinUCBState:
        del prob  # deterministic: weight 1
        x = augment(x, bias)
        weight, steps = discount.round_weight(hp.gamma, state.steps)
        # the same product as select's (and LinUCB's), so gamma = 1 is LinUCB bitwise
        u = jnp.einsum("kij,j->ki", state.a_inv, x)[action]
        outer = jnp.outer(x, x)
        loss = jnp.asarray(loss, jnp.float32)
        return DLinUCBState(
            a_inv=state.a_inv.at[action].set(
                ridge.downdate(state.a_inv[action], u, x, weight)
            ),
            b=state.b.at[action].add(weight * loss * x),
            design=state.design.at[action].add(weight * outer),
            design_sq=state.design_sq.at[action].add((weight * weight) * outer),
            count=state.count.at[action].add(1),
            steps=steps,
        )

    def refresh(state: DLinUCBState, hp: Hyper) -> DLinUCBState:
        a_inv, design, b, decay = discount.reanchor(
            state.a_inv, state.design, state.b, hp.gamma, hp.reg, state.steps
        )
        design_sq = discount.replenish(state.design_sq, hp.reg, decay * decay)
        return DLinUCBState(
            a_inv, b, design, design_sq, state.count, jnp.zeros_like(state.steps)
        )

    def theta(state: DLinUCBState) -> jax.Array:
        return jnp.einsum("kij,kj->ki", state.a_inv, state.b)

    options = dict(bias=bias, restore_every=restore_every)
    return Bandit(
        "dlinucb", num_arms, dim, init, select, update, refresh, theta,
        max_refresh_every=restore_every, options=tuple(sorted(options.items())),
    )  # fmt: skip
