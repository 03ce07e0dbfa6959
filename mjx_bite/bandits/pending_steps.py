"""D-LinUCB's deferred form: the block's rank-1 steps, kept apart from P_0 and M_0.

The learner (dlinucb.py) leaves P_0 = W^-1 and M_0 as they were at the last
refresh and records each round's step (u = P x, m = M x, c, c^2 (1 + q), arm)
in a slot of a buffer of R slots; `now_products` accounts for the buffer
exactly when the learner reads M_now x and P_now x, and `flush` applies it in
bulk at the refresh:

    P_now = P_0 - sum_j c_j u_j u_j^T,   M_now = M_0 + H + H^T,
    H = sum_j u_j (c_j^2 (1 + q_j) / 2 u_j - c_j m_j)^T   (over arm a's slots).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

EXACT = jax.lax.Precision.HIGHEST  # small products; never TF32 on the statistics


class Pending(NamedTuple):
    """The block's rank-1 steps, not yet applied to P_0 and M_0 (R slots).

    Slot j holds round j since the last refresh (the state's `filled` slots are
    in use; unused slots are zero, so they add nothing).
    """

    u: jax.Array  # [R, d'] float32 u_j = P_j x_j (P before step j)
    m: jax.Array  # [R, d'] float32 m_j = M_j x_j
    scale: jax.Array  # [R] float32 c_j = w_j / (1 + w_j x_j.u_j)
    fresh: jax.Array  # [R] float32 c_j^2 (1 + x_j.m_j)
    arm: jax.Array  # [R] int32 the arm of step j


def empty(slots: int, width: int) -> Pending:
    """A buffer of R = ``slots`` steps of width d', all zero."""
    zeros = jnp.zeros((slots,), jnp.float32)
    rows = jnp.zeros((slots, width), jnp.float32)
    return Pending(rows, rows, zeros, zeros, jnp.zeros((slots,), jnp.int32))


def now_products(
    cov: jax.Array, pending: Pending, x: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """The deferred form's products at context x [d'].

    M_now x = M_0 x + sum over the block's steps j of arm a of
    (c_j^2 (1 + q_j) (u_j.x) - c_j (m_j.x)) u_j - c_j (u_j.x) m_j, and
    P_now x = P_0 x - sum_j c_j (u_j.x) u_j over the steps of that arm.

    Args:
      cov: [K, d', d'] M_0.
      pending: the buffer.
      x: [d'] context.

    Returns:
      (M_now x [K, d'] for every arm, c_j (u_j.x) [R], u_j.x [R]).
    """
    num_arms = cov.shape[0]
    ux = jnp.dot(pending.u, x, precision=EXACT)  # [R]
    mx = jnp.dot(pending.m, x, precision=EXACT)
    on_u = pending.fresh * ux - pending.scale * mx  # [R]
    on_m = pending.scale * ux
    # each slot's row summed into its arm's (R d' work, not K R d')
    rows = on_u[:, None] * pending.u - on_m[:, None] * pending.m  # [R, d']
    stale = jnp.einsum("kij,j->ki", cov, x)  # the one pass over [K, d', d']
    m_now = stale + jax.ops.segment_sum(rows, pending.arm, num_arms)
    return m_now, on_m, ux


def flush(
    a_inv: jax.Array, cov: jax.Array, pending: Pending
) -> tuple[jax.Array, jax.Array]:
    """(P_now, M_now) [K, d', d']: the buffer's steps applied in bulk.

    Two batched products of [d', R] by [R, d'] per arm, each slot masked by its
    arm (K R d'^2 multiply-adds per matrix, K times the steps' own; grouping
    each arm's slots into single-arm tiles of 8 cut that to about a quarter but
    ran no faster on the 2-core CPU). P_now is then exactly symmetrised (M_now
    is symmetric by construction: H + H^T).

    Args:
      a_inv: [K, d', d'] P_0.
      cov: [K, d', d'] M_0.
      pending: the buffer (unused slots zero).
    """
    owners = jax.nn.one_hot(pending.arm, a_inv.shape[0], dtype=jnp.float32)  # [R, K]
    half = 0.5 * pending.fresh[:, None] * pending.u - pending.scale[:, None] * pending.m
    a_inv = a_inv - jnp.einsum(
        "rk,ri,rj->kij", owners * pending.scale[:, None], pending.u, pending.u,
        precision=EXACT,
    )  # fmt: skip
    lift = jnp.einsum("rk,ri,rj->kij", owners, pending.u, half, precision=EXACT)
    cov = cov + (lift + jnp.swapaxes(lift, 1, 2))
    return 0.5 * (a_inv + jnp.swapaxes(a_inv, 1, 2)), cov
