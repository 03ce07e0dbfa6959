"""LinUCB and epsilon-greedy over a finite context pool, in pool coordinates.

When every context a learner can see is a row of a fixed pool Z [m, d'] (an
outcome table's instances, a synthetic bandit's pool), the per-arm ridge
statistics need never be held at width d'. The learner keeps, per arm,

    H_a = Z A_a^-1 Z^T    [m, m]   (every pairwise x_i^T A_a^-1 x_j)
    g_a = Z theta0_a      [m]      (the prior's loss estimate at each pool row,
                                    theta0_a = A0_a^-1 b0_a, fixed)
    r_a                   [m]      (sum over observations at row j of
                                    w (c - g_a[j]), at position j)

and then, exactly (A_a = A0_a + Z^T N_a Z, b_a = b0_a + Z^T s_a, N_a the
per-row observation weights and s_a the weighted loss sums):

    theta_a . x_j   = g_a[j] + H_a[j] . r_a
    x_j^T A_a^-1 x_j = H_a[j, j]

since Z A^-1 b0 = Z theta0 - H N Z theta0 and r = s - N g. An observation
(x_j, c, weight w) on arm a is the Sherman-Morrison step written in pool
coordinates: with h = H_a[:, j] (= Z A_a^-1 x_j),

    H_a <- H_a - w h h^T / (1 + w h[j]),    r_a[j] += w (c - g_a[j]).

So the learner is the same LinUCB / epsilon-greedy as linucb.py / egreedy.py
(the same decisions up to float32 rounding, checked against the float64
reference), with state K (m^2 + 2m) instead of K (d'^2 + 2d'), and a step reads
K rows of H and rewrites one arm's [m, m] block instead of reading K [d', d']
inverses. It pays where m < d': the full-scale sweep has m = 960 unseen-food
instances at d' = 2049. The estimate is recomputed from H and r at every step
(nothing incremental to drift), like LinUCB's score in linucb.py.

A "published" prior (bandits/prior.py) scores an arm that has not been played
with its least-squares fit Prior.theta0 (not the ridge estimate A0^-1 b0
above) and the width of A^-1 = I / reg; in pool coordinates that is
f_a = Z Prior.theta0_a [m] and x_j.x_j / reg, kept as `prior_fit` and
`norm_sq`. The statistics (H, g) start from the prior's (xx, xc) as usual, so
after its first play an arm is the ordinary learner.

The learner's context input is the pool position j ([] int32, `Round.index`),
not the context vector: `Bandit.takes_index` is set, and `run.make_run` feeds
it `Round.index`. Its `init` takes a `Pool` (the pool's raw contexts and the
warm-start prior) in place of the prior.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from mjx_bite.bandits import egreedy, lints, ridge
from mjx_bite.bandits.base import Bandit, Hyper, Prior, augment
from mjx_bite.bandits.prior import scaled_prior, unplayed_override

# LinTS keeps LinUCB's statistics, so it has the same pooled form. The discounted
# learners (dlinucb, degreedy) have none: their refresh shifts V by a multiple of
# I, which H = Z V^-1 Z^T cannot follow without the d'-wide inverse.
ALGORITHMS = ("linucb", "egreedy", "lints")


class Pool(NamedTuple):
    """What a pooled learner starts from: the pool and the usual warm start."""

    contexts: jax.Array  # [m, d] float32 raw contexts (without the bias feature)
    prior: Prior | None  # warm-start statistics at width d', or None


class PooledState(NamedTuple):
    """State of one pooled learner (m pool rows, K arms)."""

    gram: jax.Array  # [K, m, m] float32 H_a = Z A_a^-1 Z^T, exactly symmetric
    prior_loss: jax.Array  # [K, m] float32 g_a = Z theta0_a (constant)
    residual: jax.Array  # [K, m] float32 r_a, weighted (c - g) summed per row
    count: jax.Array  # [K] int32 pulls per arm
    # a "published" prior only (else None): scores of arms not yet played
    prior_fit: jax.Array | None = None  # [K, m] float32 Z theta0_a
    norm_sq: jax.Array | None = None  # [m] float32 x_j.x_j


def make_pooled(
    name: str,
    num_arms: int,
    dim: int,
    pool_size: int,
    *,
    bias: bool = True,
    importance_weighted: bool = True,
) -> Bandit:
    """Makes LinUCB or epsilon-greedy in pool coordinates.

    Args:
      name: "linucb", "egreedy" or "lints".
      num_arms: K.
      dim: raw context width d (of the pool's rows).
      pool_size: m, rows of the pool (static: it sets the state's shape).
      bias: prepend a constant-1 feature, as linucb.py / egreedy.py.
      importance_weighted: epsilon-greedy weights updates by 1/p (True) or 1.

    Returns:
      A Bandit with takes_index=True: select(key, state, j, hp) and
      update(state, j, action, loss, prob, hp) take the pool position j [] int32;
      init(hp, pool) takes a Pool; theta(state) returns the loss estimates at
      every pool row, [K, m] (the d'-wide estimates are not kept).
    """
    if name not in ALGORITHMS:
        raise ValueError(f"no pooled form of {name!r}; pooled forms: {ALGORITHMS}")
    if not (isinstance(pool_size, int) and pool_size >= 1):
        raise ValueError(f"pool_size must be a positive integer, got {pool_size!r}")
    width = dim + int(bias)
    is_linucb = name in ("linucb", "lints")  # the same statistics, weight 1
    weighted = importance_weighted and not is_linucb

    def init(hp: Hyper, pool: Pool) -> PooledState:
        z = jax.vmap(lambda x: augment(x, bias))(pool.contexts)  # [m, d']
        if z.shape != (pool_size, width):
            raise ValueError(
                f"pool contexts are {pool.contexts.shape}; the learner was made for "
                f"[{pool_size}, {dim}]"
            )
        prior = scaled_prior(pool.prior, hp.strength)
        if prior is None:  # A0 = reg I, b0 = 0: H = Z Z^T / reg for every arm
            reg = jnp.asarray(hp.reg, jnp.float32)
            gram = jnp.broadcast_to(z @ z.T / reg, (num_arms, pool_size, pool_size))
            prior_loss = jnp.zeros((num_arms, pool_size), jnp.float32)
        else:
            a_inv, b0, _ = ridge.initial_statistics(num_arms, width, hp.reg, prior)
            za = jnp.einsum("mi,kij->kmj", z, a_inv)  # [K, m, d'] Z A0^-1
            gram = jnp.einsum("kmj,nj->kmn", za, z)
            gram = 0.5 * (gram + jnp.swapaxes(gram, 1, 2))
            prior_loss = jnp.einsum("kmj,kj->km", za, b0)
        theta0 = ridge.prior_fit(num_arms, width, prior)
        return PooledState(
            gram=gram,
            prior_loss=prior_loss,
            residual=jnp.zeros((num_arms, pool_size), jnp.float32),
            count=jnp.zeros((num_arms,), jnp.int32),
            prior_fit=None if theta0 is None else theta0 @ z.T,
            norm_sq=None if theta0 is None else jnp.einsum("mi,mi->m", z, z),
        )

    def select(key: jax.Array, state: PooledState, j: jax.Array, hp: Hyper):
        if name == "lints":  # sampled scores, as lints.py
            mean, width_sq = pool_mean_width(state, j, hp)
            scale = jnp.asarray(hp.alpha, jnp.float32) * jnp.sqrt(width_sq)
            score = mean + scale * jax.random.normal(key, (num_arms,), jnp.float32)
            action = jnp.argmin(score).astype(jnp.int32)
            return action, lints.argmin_probability(mean, scale, action)
        score = pool_scores(state, j, hp, is_linucb)
        if not is_linucb:
            return egreedy.explore(key, score, hp.epsilon)
        return jnp.argmin(score).astype(jnp.int32), jnp.float32(1.0)

    def update(state: PooledState, j, action, loss, prob, hp: Hyper) -> PooledState:
        del hp
        weight = 1.0 / jnp.asarray(prob, jnp.float32) if weighted else 1.0
        weight = jnp.asarray(weight, jnp.float32)
        h = state.gram[action, :, j]  # Z A^-1 x_j
        scale = weight / (1.0 + weight * h[j])
        # a scatter-add of the correction: the old [m, m] block is never gathered
        # out (2.0x the learner-steps/s of gather-and-set on the 2-core CPU)
        gram = state.gram.at[action].add(-scale * jnp.outer(h, h))
        step = weight * (jnp.asarray(loss, jnp.float32) - state.prior_loss[action, j])
        return state._replace(
            gram=gram,
            residual=state.residual.at[action, j].add(step),
            count=state.count.at[action].add(1),
        )

    def refresh(state: PooledState, hp: Hyper) -> PooledState:
        del hp  # the estimate is re-derived from H and r at every step
        return state

    def theta(state: PooledState) -> jax.Array:
        """[K, m] loss estimates theta_a . x_j at every pool row."""
        est = state.prior_loss + jnp.einsum("kjm,km->kj", state.gram, state.residual)
        if state.prior_fit is not None:  # what select scores with
            est = jnp.where((state.count == 0)[:, None], state.prior_fit, est)
        return est

    options = dict(bias=bias, form="pooled", pool_size=pool_size)
    if not is_linucb:
        options["importance_weighted"] = importance_weighted
    return Bandit(
        name, num_arms, dim, init, select, update, refresh, theta,
        options=tuple(sorted(options.items())), takes_index=True,
    )  # fmt: skip


def pool_scores(state: PooledState, j: jax.Array, hp: Hyper, linucb: bool) -> jax.Array:
    """[K] scores of pool row j (the learner picks the lowest).

    LinUCB: theta_a.x_j - alpha sqrt(x_j^T A_a^-1 x_j); epsilon-greedy: theta_a.x_j.
    """
    mean, width_sq = pool_mean_width(state, j, hp)
    if not linucb:
        return mean
    return mean - jnp.asarray(hp.alpha, jnp.float32) * jnp.sqrt(width_sq)


def pool_mean_width(
    state: PooledState, j: jax.Array, hp: Hyper
) -> tuple[jax.Array, jax.Array]:
    """([K] theta_a.x_j, [K] x_j^T A_a^-1 x_j) at pool row j.

    Under a "published" prior, arms not yet played read the prior's fit and the
    width of I / reg instead (prior.unplayed_override).
    """
    rows = state.gram[:, j, :]  # [K, m] H_a[j]
    mean = state.prior_loss[:, j] + jnp.einsum("km,km->k", rows, state.residual)
    width_sq = jnp.maximum(rows[:, j], 0.0)
    if state.prior_fit is not None:  # unplayed arms: the prior's fit, I / reg
        cold = state.norm_sq[j] / jnp.asarray(hp.reg, jnp.float32)
        mean, width_sq = unplayed_override(
            state.count, mean, width_sq, state.prior_fit[:, j], cold
        )
    return mean, width_sq


def pooled_form_of(
    bandit: Bandit, pool_size: int, even_if_wider: bool = False
) -> Bandit | None:
    """The pooled form of a dense learner, or None where it has none.

    None for other algorithms, for learners that store A (refactor=True: their
    refresh re-factorises, which the pooled form has no use for), and, unless
    `even_if_wider`, when the pool is not narrower than the augmented width
    (m >= d'), where it saves no memory.
    """
    opts = dict(bandit.options)
    if bandit.takes_index or bandit.name not in ALGORITHMS or opts.get("refactor"):
        return None
    bias = bool(opts.get("bias", True))
    if pool_size >= bandit.dim + int(bias) and not even_if_wider:
        return None
    kwargs = dict(bias=bias)
    if bandit.name == "egreedy":
        kwargs["importance_weighted"] = bool(opts.get("importance_weighted", True))
    return make_pooled(bandit.name, bandit.num_arms, bandit.dim, pool_size, **kwargs)
