"""Types shared by every learner: hyperparameters, warm-start prior, Bandit."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

ArrayLike = jax.Array | float


class Hyper(NamedTuple):
    """Hyperparameters of every learner; fields may be traced arrays (swept by vmap).

    An algorithm ignores the fields it does not use (alpha for egreedy, epsilon for
    linucb, gamma for the undiscounted learners). LinTS reads alpha as its posterior
    scale v (both are exploration scales, so a sweep keeps one alpha axis).
    """

    alpha: ArrayLike = 0.05  # [] LinUCB width multiplier / LinTS scale v, >= 0
    reg: ArrayLike = 1.0  # [] ridge regulariser lambda, > 0
    epsilon: ArrayLike = 0.0  # [] exploration probability of egreedy, in [0, 1]
    gamma: ArrayLike = 1.0  # [] discount per round (dlinucb, degreedy), in (0, 1]
    # [] > 0: the prior's statistics weigh as this many attempts per arm
    # (prior.scaled_prior); inf keeps them as built. Vmapping a Hyper maps every
    # field, so give it as an array there too (`broadcast_hyper`).
    strength: ArrayLike = float("inf")


class Prior(NamedTuple):
    """Sufficient statistics of earlier data (bandits/prior.py has the forms).

    The learner starts from A_a = reg * I + xx[a] and b_a = xc[a], both scaled by
    Hyper.strength / weight[a] (prior.scaled_prior). With theta0 (the "published"
    form), an arm that has not been played yet is scored with theta0[a] and the
    width of A^-1 = I / reg instead (prior.unplayed_override). d' = d + 1 when
    the learner prepends the bias feature.
    """

    xx: jax.Array  # [K, d', d'] float32, sum over earlier rows of w x x^T
    xc: jax.Array  # [K, d'] float32, sum over earlier rows of w c x
    theta0: jax.Array | None = None  # [K, d'] float32 "published" fit, else None
    weight: jax.Array | None = None  # [K] float32 sum of the rows' w per arm


class Bandit(NamedTuple):
    """A learner as pure functions over its state (optax-style).

    Attributes:
      name: registry name.
      num_arms: K.
      dim: raw context width d (the bias feature, if any, is added internally).
      init: (hyper, prior=None) -> state.
      select: (key, state, x [d], hyper) -> (action [] int32, prob [] float32), where
        prob is the probability with which the learner picked that action.
      update: (state, x [d], action [], loss [], prob [], hyper) -> state.
      refresh: (state, hyper) -> state. Re-derives numerically drifting quantities
        and empties buffers; the runner calls it every `refresh_every` rounds. It
        never changes the learner's statistics, only how accurately they are
        represented.
      theta: (state) -> [K, d'] current ridge estimates (for inspection and tests).
      max_refresh_every: None, or the most rounds the learner may go between
        refreshes (a buffer that `refresh` empties); the runner's refresh
        interval is capped at it.
      restore: None, or (state, hyper) -> state: a refresh that also restores
        what a learner lets decay between restores (the discounted learners'
        regulariser, bandits/discount.py); the runner calls it instead of
        `refresh` every `restore_every` rounds (mjx_bite/round_blocks.py).
      restore_every: the rounds between restores (with `restore`).
      options: the factory's static options as sorted (name, value) pairs; part
        of every cache key that holds the learner's results.
      takes_index: the learner reads the row of the context in the env's
        context pool (`Round.index`) instead of the context itself
        (bandits/pooled.py); select/update then take that [] int32 row as x.
    """

    name: str
    num_arms: int
    dim: int
    init: Callable[..., Any]
    select: Callable[..., tuple[jax.Array, jax.Array]]
    update: Callable[..., Any]
    refresh: Callable[..., Any]
    theta: Callable[..., jax.Array]
    max_refresh_every: int | None = None
    options: tuple[tuple[str, Any], ...] = ()
    takes_index: bool = False
    restore: Callable[..., Any] | None = None
    restore_every: int | None = None


def broadcast_hyper(hp: Hyper, num: int) -> Hyper:
    """Every field of hp as a [num] float32 array (a learner axis for vmap).

    Args:
      hp: scalars or arrays broadcastable to [num] (e.g. a field left at its
        scalar default).
      num: L.

    Returns:
      Hyper with each leaf [L] float32.
    """
    return Hyper(*(jnp.broadcast_to(jnp.asarray(v, jnp.float32), (num,)) for v in hp))


def augment(x: jax.Array, bias: bool) -> jax.Array:
    """Prepends the constant-1 bias feature when `bias` is set.

    Args:
      x: [d] raw context.
      bias: static flag.

    Returns:
      [d + bias] float32 context as the linear model sees it.
    """
    x = jnp.asarray(x, jnp.float32)
    if not bias:
        return x
    return jnp.concatenate([jnp.ones((1,), jnp.float32), x])
