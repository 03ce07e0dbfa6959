"""A synthetic linear-logistic bandit: contexts from a fixed pool, Bernoulli losses.

It needs no simulation, so the bandit engine is complete and testable on its own.
Each arm a has a weight vector w_a; a context x from the pool fails arm a with
probability sigmoid(scale * (w_a . x) + offset_a).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.run import Env, Round


class SyntheticParams(NamedTuple):
    pool: jax.Array  # [P, d] float32 contexts, ||x|| = 1
    mean_loss: jax.Array  # [P, K] float32 failure probability of each arm


def make_synthetic(
    key: jax.Array,
    dim: int,
    num_arms: int = 6,
    pool_size: int = 512,
    scale: float = 4.0,
) -> tuple[Env, SyntheticParams]:
    """Builds the environment and its params from an explicit key.

    Args:
      key: PRNG key for the pool and the arm weights.
      dim: d >= 1.
      num_arms: K.
      pool_size: P distinct contexts (each round draws one uniformly).
      scale: logit scale; larger makes the best arm clearer.

    Returns:
      (env, params).
    """
    if dim < 1 or num_arms < 1 or pool_size < 1:
        raise ValueError(
            f"dim, num_arms and pool_size must be >= 1; got {dim}, {num_arms}, "
            f"{pool_size}"
        )
    key_pool, key_w, key_b = jax.random.split(key, 3)
    pool = jax.random.normal(key_pool, (pool_size, dim), jnp.float32)
    pool = pool / jnp.linalg.norm(pool, axis=1, keepdims=True)
    weights = jax.random.normal(key_w, (num_arms, dim), jnp.float32)
    weights = weights / jnp.linalg.norm(weights, axis=1, keepdims=True)
    offset = jax.random.uniform(key_b, (num_arms,), jnp.float32, -0.5, 0.5)
    mean_loss = jax.nn.sigmoid(scale * pool @ weights.T + offset[None, :])
    return synthetic_env(dim, num_arms, pool_size), SyntheticParams(pool, mean_loss)


def synthetic_env(dim: int, num_arms: int, pool_size: int) -> Env:
    """The Env functions of the synthetic bandit (stateless)."""

    def reset(key, params):
        del key, params
        return ()

    def observe(key, params: SyntheticParams, state, t):
        del state, t
        row = jax.random.randint(key, (), 0, pool_size, jnp.int32)
        return Round(params.pool[row], params.mean_loss[row], row, index=row)

    def loss(key, params: SyntheticParams, state, rnd: Round, action):
        del state
        fail = jax.random.uniform(key) < params.mean_loss[rnd.info, action]
        return fail.astype(jnp.float32)

    def context_pool(params: SyntheticParams):
        return np.asarray(params.pool)

    return Env(num_arms, dim, reset, observe, loss, context_pool)


class SyntheticSpec(NamedTuple):
    """Fields of the registered "synthetic" environment (configs/bandit.py env)."""

    seed: int = 0  # key of the pool and the arm weights
    pool_size: int = 512  # P distinct contexts
    scale: float = 4.0  # logit scale of the arms' failure probabilities


def validate(spec: SyntheticSpec, dims, num_arms: int, horizon: int) -> None:
    """ValueError naming a bad field of the synthetic environment."""
    del dims, num_arms, horizon
    if spec.pool_size < 1:
        raise ValueError(f"env.pool_size must be >= 1, got {spec.pool_size}")
    if not (np.isfinite(spec.scale) and spec.scale > 0):
        raise ValueError(f"env.scale must be a positive number, got {spec.scale}")


def make(spec: SyntheticSpec, dim: int, *, num_arms: int = 6, **unused):
    """(Env, SyntheticParams, None): the pool and weights from key(spec.seed)."""
    del unused  # cache_dir, horizon, prior_form: nothing cached, no prior
    env, params = make_synthetic(
        jax.random.key(int(spec.seed)),
        dim,
        num_arms,
        pool_size=int(spec.pool_size),
        scale=float(spec.scale),
    )
    return env, params, None
