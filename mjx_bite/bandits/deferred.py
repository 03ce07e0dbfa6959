"""Deferred Sherman-Morrison: keep the rank-1 corrections, apply them in bulk.

A chain of rank-1 downdates of one arm's inverse,
A_j^-1 = A_{j-1}^-1 - s_j u_j u_j^T with u_j = A_{j-1}^-1 x_j and
s_j = w_j / (1 + w_j x_j.u_j), sums exactly to
A_now^-1 = A_0^-1 - sum_j s_j u_j u_j^T. So a learner can leave its [K, d', d']
inverses untouched for M rounds, keep (u_j, s_j, arm_j) in a small buffer, and
still compute every A_now^-1 x exactly:

  A_now,a^-1 x = A_0,a^-1 x - sum_{j: arm_j = a} s_j u_j (u_j.x).

Why: with the inverses written in place every round, a learner-step reads all K
inverses (select) and then reads and writes the chosen one again (gather,
downdate, scatter): on an H100 the step took as long as about 11 / 6 passes over
the inverses (the README's table of rates). Deferred, a step reads the K
inverses once plus the buffer (M * d' floats), and `flush` reads and writes them
once every M rounds: (K + 2K / M) / K passes, 1.06 at K = 6, M = 32. The
corrections are applied one arm at a time, each as one product at full float32
precision added in place, so a flush needs one arm's [d', d'] correction beside
the inverses (1/K of them), not a second copy of all of them.

The buffer holds at most M corrections: whoever steps the learner must flush at
least every M updates (the runner does, via `Bandit.max_refresh_every`); one more
update turns the learner's scores and estimates into NaN.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Pending(NamedTuple):
    """Corrections not yet applied to the inverses (M slots)."""

    u: jax.Array  # [M, d'] float32 u_j = A^-1 x_j at the time of update j
    scale: jax.Array  # [M] float32 s_j (0 in unused slots)
    arm: jax.Array  # [M] int32 arm of update j
    count: jax.Array  # [] int32 slots in use


def empty(slots: int, width: int) -> Pending:
    """An empty buffer of ``slots`` corrections of width d'."""
    return Pending(
        u=jnp.zeros((slots, width), jnp.float32),
        scale=jnp.zeros((slots,), jnp.float32),
        arm=jnp.zeros((slots,), jnp.int32),
        count=jnp.zeros((), jnp.int32),
    )


def _arm_scales(pending: Pending, num_arms: int) -> jax.Array:
    """[M, K]: s_j in column arm_j of row j, 0 elsewhere (each correction's arm)."""
    owner = jax.nn.one_hot(pending.arm, num_arms, dtype=jnp.float32)
    return owner * pending.scale[:, None]


def corrected_products(
    stale: jax.Array, pending: Pending, x: jax.Array, num_arms: int
) -> jax.Array:
    """A_now,a^-1 x for every arm [K, d'] from A_0^-1 x ``stale`` [K, d']."""
    exact = jax.lax.Precision.HIGHEST  # small products; never TF32
    ux = jnp.dot(pending.u, x, precision=exact)  # [M] u_j.x
    coef = _arm_scales(pending, num_arms) * ux[:, None]  # [M, K] s_j (u_j.x)
    return stale - jnp.einsum("mk,mi->ki", coef, pending.u, precision=exact)


def push(
    pending: Pending, u: jax.Array, x: jax.Array, arm: jax.Array, weight: jax.Array
) -> Pending:
    """Records the downdate of ``arm`` by weight * x x^T, with u = A_now^-1 x."""
    scale = weight / (1.0 + weight * jnp.dot(x, u))
    slots = pending.scale.shape[0]
    # A full buffer (no refresh for M updates) must not drop a correction
    # silently: the extra one goes into the last slot as NaN, which poisons every
    # later score and theta, so the misuse shows.
    scale = jnp.where(pending.count < slots, scale, jnp.nan)
    slot = jnp.minimum(pending.count, slots - 1)
    return Pending(
        u=pending.u.at[slot].set(u),
        scale=pending.scale.at[slot].set(scale),
        arm=pending.arm.at[slot].set(jnp.asarray(arm, jnp.int32)),
        count=pending.count + 1,
    )


def flush(a_inv: jax.Array, pending: Pending) -> tuple[jax.Array, Pending]:
    """Applies every pending correction to a_inv [K, d', d']; empties the buffer.

    A loop over the K arms adds arm a's correction -sum_{j: arm_j = a} s_j u_j u_j^T
    into a_inv[a] in place, so the only temporary the size of an inverse is one
    arm's correction: XLA updates the loop's carry where it lies (a scatter-add
    whose index is promised in bounds, which vmap keeps a plain in-place update),
    while the product of all K corrections at once would be a second
    [K, d', d'] array beside the inverses, as large as the learner's state. Each
    arm's product is the same contraction, term for term, as that batched one.
    """
    num_arms = a_inv.shape[0]
    scales = _arm_scales(pending, num_arms)  # [M, K]
    exact = jax.lax.Precision.HIGHEST  # no TF32 on the inverses
    in_bounds = "promise_in_bounds"  # 0 <= arm < K by the loop's range

    def one_arm(arm: jax.Array, a_inv: jax.Array) -> jax.Array:
        scale = scales.at[:, arm].get(mode=in_bounds)[:, None]  # [M, 1]
        correction = jnp.einsum(
            "mk,mi,mj->kij", scale, pending.u, pending.u, precision=exact
        )[0]  # [d', d']
        return a_inv.at[arm].add(-correction, mode=in_bounds)

    a_inv = jax.lax.fori_loop(0, num_arms, one_arm, a_inv)
    return a_inv, empty(*pending.u.shape)
