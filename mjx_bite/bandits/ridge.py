"""Per-arm ridge statistics kept as inverses, updated with Sherman-Morrison.

Both learners keep, for every arm a, A_a^-1 and b_a where
A_a = reg * I + xx_a + sum_t w_t x_t x_t^T and b_a = xc_a + sum_t w_t c_t x_t.

Numerics (float32): the rank-1 downdate A^-1 <- A^-1 - w u u^T / (1 + w x.u), with
u = A^-1 x, preserves the exact symmetry of A^-1 (u_i u_j == u_j u_i bitwise), and
keeps it positive definite because 1 + w x.u > 0. Its rounding error grows slowly
with the number of updates and with cond(A); for long horizons at a tiny `reg` the
learners can also store A itself (`refactor=True`) and re-factorise A^-1 from it with
a Cholesky solve at every refresh (the runner's `refresh_every` rounds), which
bounds the drift at the price of twice the memory.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import jax.scipy.linalg as jsl

from mjx_bite.bandits.base import Hyper, Prior
from mjx_bite.bandits.prior import scaled_prior


def start(
    num_arms: int, dim: int, hp: Hyper, prior: Prior | None
) -> tuple[dict, jax.Array]:
    """A learner's first statistics, its prior weighed as hp.strength attempts.

    Args:
      num_arms: K.
      dim: d' (augmented width).
      hp: the learner's Hyper (reg, strength).
      prior: warm-start statistics or None.

    Returns:
      ({a_inv [K, d', d'], b [K, d'], theta [K, d'] = A^-1 b}, gram [K, d', d']),
      float32.
    """
    a_inv, b, gram = initial_statistics(
        num_arms, dim, hp.reg, scaled_prior(prior, hp.strength)
    )
    return dict(a_inv=a_inv, b=b, theta=jnp.einsum("kij,kj->ki", a_inv, b)), gram


def initial_statistics(
    num_arms: int, dim: int, reg: jax.Array, prior: Prior | None
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Builds A^-1, b and A at the start of learning.

    Args:
      num_arms: K.
      dim: d' (augmented width).
      reg: [] ridge regulariser, > 0.
      prior: warm-start statistics or None.

    Returns:
      (a_inv [K, d', d'], b [K, d'], gram [K, d', d']) in float32.
    """
    reg = jnp.asarray(reg, jnp.float32)
    eye = jnp.eye(dim, dtype=jnp.float32)
    if prior is None:
        a_inv = jnp.broadcast_to(eye / reg, (num_arms, dim, dim))
        gram = jnp.broadcast_to(eye * reg, (num_arms, dim, dim))
        return a_inv, jnp.zeros((num_arms, dim), jnp.float32), gram
    xx = jnp.asarray(prior.xx, jnp.float32)
    if xx.shape != (num_arms, dim, dim) or prior.xc.shape != (num_arms, dim):
        raise ValueError(
            f"prior has shapes xx {xx.shape}, xc {prior.xc.shape}; the learner needs "
            f"xx {(num_arms, dim, dim)} and xc {(num_arms, dim)} (d' includes the bias)"
        )
    gram = xx + reg * eye[None]
    a_inv = jax.vmap(invert_spd)(gram)
    return a_inv, jnp.asarray(prior.xc, jnp.float32), gram


def prior_fit(num_arms: int, dim: int, prior: Prior | None) -> jax.Array | None:
    """The prior's theta0 [K, d'] float32 (a "published" prior), else None."""
    if prior is None or prior.theta0 is None:
        return None
    theta0 = jnp.asarray(prior.theta0, jnp.float32)
    if theta0.shape != (num_arms, dim):
        raise ValueError(
            f"prior has theta0 of shape {theta0.shape}; the learner needs "
            f"{(num_arms, dim)} (d' includes the bias)"
        )
    return theta0


def invert_spd(gram: jax.Array) -> jax.Array:
    """Inverse of a symmetric positive-definite matrix, exactly symmetrised.

    Args:
      gram: [d', d'].

    Returns:
      [d', d'] inverse.
    """
    eye = jnp.eye(gram.shape[-1], dtype=gram.dtype)
    inv = jsl.cho_solve(jsl.cho_factor(gram, lower=True), eye)
    return 0.5 * (inv + inv.T)


def downdate(
    a_inv_arm: jax.Array, u: jax.Array, x: jax.Array, weight: jax.Array
) -> jax.Array:
    """Sherman-Morrison: (A + w x x^T)^-1 from A^-1 and u = A^-1 x.

    Args:
      a_inv_arm: [d', d'] current inverse of one arm.
      u: [d'] A^-1 x.
      x: [d'] context.
      weight: [] w > 0.

    Returns:
      [d', d'] updated inverse.
    """
    return a_inv_arm + rank_one_correction(u, x, weight)


def rank_one_correction(u: jax.Array, x: jax.Array, weight: jax.Array) -> jax.Array:
    """-w u u^T / (1 + w x.u) [d', d']: what Sherman-Morrison adds to A^-1."""
    scale = weight / (1.0 + weight * jnp.dot(x, u))
    return -scale * jnp.outer(u, u)


def downdate_arm(
    a_inv: jax.Array, action: jax.Array, u: jax.Array, x: jax.Array, weight: jax.Array
) -> jax.Array:
    """``downdate`` of arm ``action`` of a_inv [K, d', d'], as a scatter-add.

    The correction needs only u and x, so adding it in place avoids gathering the
    old [d', d'] block out first. Used where u came from that one arm alone
    (egreedy): on the 2-core CPU its vmapped update ran 1.2-1.3x faster than
    gather-and-set. For LinUCB, whose select already reads every arm, it is the
    update_form "add" (0.9-1.1x of "set" there at d = 128 / 512).

    Args:
      a_inv: [K, d', d'] inverses of every arm.
      action: [] int32 the arm to update.
      u: [d'] A_action^-1 x.
      x: [d'] context.
      weight: [] w > 0.

    Returns:
      [K, d', d'] with arm ``action`` updated.
    """
    return a_inv.at[action].add(rank_one_correction(u, x, weight))
