"""Epsilon-greedy over per-arm ridge regression, optionally importance weighted.

With probability epsilon the learner picks uniformly among the K arms, otherwise
argmin_a theta_a.x (ties to the lowest index). Updates weight each observation by
1/p (the published system's choice, unbiased under exploration) or by 1.

References:
  Gordon et al. "Adaptive Robot-Assisted Feeding: An Online Learning Framework for
  Acquiring Previously-Unseen Food Items", IROS 2020.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from mjx_bite.bandits import ridge
from mjx_bite.bandits.base import Bandit, Hyper, Prior, augment
from mjx_bite.bandits.prior import unplayed_override


class EGreedyState(NamedTuple):
    """State of one epsilon-greedy learner (d' = d + 1 with the bias feature)."""

    a_inv: jax.Array  # [K, d', d'] float32 per-arm inverse design matrix
    b: jax.Array  # [K, d'] float32 per-arm weighted sum of c x (plus the prior's)
    theta: (
        jax.Array
    )  # [K, d'] float32 A^-1 b, kept incrementally, re-derived at refresh
    gram: jax.Array | None  # [K, d', d'] float32 A itself, only with refactor=True
    count: jax.Array  # [K] int32 pulls per arm
    # [K, d'] float32 a "published" prior's fit, scoring arms not yet played;
    # None for other priors
    theta0: jax.Array | None = None


def explore(
    key: jax.Array, score: jax.Array, epsilon: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Epsilon-greedy decision over scores [K] (lowest wins, ties to the lowest arm).

    Returns:
      (action [] int32, prob [] float32 with which that action was picked).
    """
    num_arms = score.shape[0]
    greedy = jnp.argmin(score).astype(jnp.int32)
    key_explore, key_arm = jax.random.split(key)
    epsilon = jnp.asarray(epsilon, jnp.float32)
    explores = jax.random.uniform(key_explore) < epsilon
    random_arm = jax.random.randint(key_arm, (), 0, num_arms, jnp.int32)
    action = jnp.where(explores, random_arm, greedy)
    uniform = epsilon / num_arms
    prob = jnp.where(action == greedy, 1.0 - epsilon + uniform, uniform)
    return action, prob.astype(jnp.float32)


def make_egreedy(
    num_arms: int,
    dim: int,
    *,
    bias: bool = True,
    importance_weighted: bool = True,
    refactor: bool = False,
) -> Bandit:
    """Makes an epsilon-greedy learner (epsilon = 0 is the greedy learner).

    theta is kept incrementally (theta_a += w (c - theta_a.x) / (1 + w x.u) u with
    u = A_a^-1 x), so `select` reads only theta [K, d'] and a step touches one
    inverse; `refresh` re-derives theta = A^-1 b to bound the float32 drift.

    Args:
      num_arms: K.
      dim: raw context width d.
      bias: prepend a constant-1 feature.
      importance_weighted: weight updates by 1/p (True) or 1 (False).
      refactor: also store A and re-factorise A^-1 from it at each refresh.

    Returns:
      A Bandit.
    """
    width = dim + int(bias)

    def init(hp: Hyper, prior: Prior | None = None) -> EGreedyState:
        first, gram = ridge.start(num_arms, width, hp, prior)
        return EGreedyState(
            **first,  # a_inv, b, theta
            gram=gram if refactor else None,
            count=jnp.zeros((num_arms,), jnp.int32),
            theta0=ridge.prior_fit(num_arms, width, prior),
        )

    def select(
        key: jax.Array, state: EGreedyState, x: jax.Array, hp: Hyper
    ) -> tuple[jax.Array, jax.Array]:
        x = augment(x, bias)
        score = state.theta @ x
        if state.theta0 is not None:  # unplayed arms: the prior's fit
            score = unplayed_override(state.count, score, None, state.theta0 @ x)[0]
        return explore(key, score, hp.epsilon)

    def update(
        state: EGreedyState,
        x: jax.Array,
        action: jax.Array,
        loss: jax.Array,
        prob: jax.Array,
        hp: Hyper,
    ) -> EGreedyState:
        del hp
        x = augment(x, bias)
        weight = 1.0 / jnp.asarray(prob, jnp.float32) if importance_weighted else 1.0
        weight = jnp.asarray(weight, jnp.float32)
        loss = jnp.asarray(loss, jnp.float32)
        u = state.a_inv[action] @ x
        theta_arm = state.theta[action]
        gain = weight * (loss - theta_arm @ x) / (1.0 + weight * jnp.dot(x, u))
        gram = state.gram
        if refactor:
            gram = gram.at[action].add(weight * jnp.outer(x, x))
        return EGreedyState(
            a_inv=ridge.downdate_arm(state.a_inv, action, u, x, weight),
            b=state.b.at[action].add(weight * loss * x),
            theta=state.theta.at[action].set(theta_arm + gain * u),
            gram=gram,
            count=state.count.at[action].add(1),
            theta0=state.theta0,
        )

    def refresh(state: EGreedyState, hp: Hyper) -> EGreedyState:
        del hp
        a_inv = state.a_inv
        if refactor:
            a_inv = jax.vmap(ridge.invert_spd)(state.gram)
        theta = jnp.einsum("kij,kj->ki", a_inv, state.b)
        return state._replace(a_inv=a_inv, theta=theta)

    def theta(state: EGreedyState) -> jax.Array:
        if state.theta0 is None:
            return state.theta
        return jnp.where((state.count == 0)[:, None], state.theta0, state.theta)

    options = dict(
        bias=bias, importance_weighted=importance_weighted, refactor=refactor
    )
    return Bandit(
        "egreedy", num_arms, dim, init, select, update, refresh, theta,
        options=tuple(sorted(options.items())),
    )  # fmt: skip
