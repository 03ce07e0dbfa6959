"""Discounted LinUCB (D-LinUCB) in loss form, with the two-matrix confidence width.

argmin_a theta_a.x - alpha * sqrt(x^T M_a x),  M_a = V_a^-1 V~_a V_a^-1, where

    V_a  = reg_t I + sum_s gamma^(t - s)  x_s x_s^T   (over the rounds arm a played)
    V~_a = reg~_t I + sum_s gamma^2(t - s) x_s x_s^T
    theta_a = V_a^-1 b_a,  b_a = sum_s gamma^(t - s) c_s x_s.

V~ is the Gram matrix with the squared weights; M = V^-1 V~ V^-1 is the covariance
of the weighted least-squares estimate in Russac et al.'s Theorem 1, and alpha
plays the role of their beta_t (as alpha does for LinUCB). Every arm is
discounted every round, so an arm left alone forgets its data and its width grows
back toward the prior's. At gamma = 1, V~ = V, M = V^-1 and the learner is LinUCB
(update_form "set": LinUCB's decisions bitwise; "deferred": up to float32
rounding, as LinUCB's own deferred form).

How the state is kept (bandits/discount.py): W = V / gamma^j, W~ = V~ / gamma^2j,
B = b / gamma^j in a frame anchored at the last refresh, so that a round adds
w x x^T to W and w^2 x x^T to W~ of the played arm alone (w = gamma^-j). M is
invariant under the frame's scale (V^-1 V~ V^-1 = W^-1 W~ W^-1) and so is theta
(= W^-1 B), so the learner keeps P = W^-1, M and theta themselves and never W or
W~. With u = P x, c = w / (1 + w x.u), m = M x and q = x.m, the round is

    P' = P - c u u^T                                  (Sherman-Morrison)
    M' = M - c (u m^T + m u^T) + c^2 (1 + q) u u^T    (= P' W~' P')
    theta' = theta + c (l - x.theta) u,   B' = B + w l x   (loss l)

(in M' the last term holds w^2 v v^T with v = P' x = c u / w).

Cost per round: `select` reads M and theta (one [K, d', d'] pass, as LinUCB's
reads A^-1: width x^T M_a x, mean theta_a.x). `update` (its m = M_a x is select's
product again) reads P of the played arm for u; update_form "set" then adds
the rank-1 and rank-2 steps to that arm's P and M in place (they need u, m and
x, not the old blocks), "deferred" writes only a slot of a buffer (u, m, c,
c^2 (1 + q), arm; pending_steps.py) that `select` and `update` read in O(R d')
and `refresh` applies in bulk before it replenishes. Memory per learner:
K (2 d'^2 + 2 d') float32 (P, M, theta, B) plus K + 1 int32 (counts, j); the
deferred form R (2 d' + 3) more.

The refresh moves the frame to now and replenishes the regulariser to reg
(W <- g W + reg (1 - g) I, W~ <- g^2 W~ + reg (1 - g^2) I with g = gamma^j; reg_t
stays in [reg gamma^R, reg] for blocks of at most R = restore_every rounds, R = 1
being the paper's recursion). It needs neither W nor W~: with
S = g I + reg (1 - g) P (symmetric positive definite, eigenvalues in [g, 1]
because W >= reg I in the frame, so its condition number is at most gamma^-R),

    P_new = S^-1 P,   M_new = g^2 S^-1 M S^-1 + reg (1 - g^2) P_new^2,
    theta_new = P_new B_new,   B_new = g B

(P_new W = S^-1, so P_new W~_new P_new expands to the M_new above). P_new =
(g W + reg (1 - g) I)^-1 by blocked Woodbury updates from P
(discount.shifted_inverse: about three [d', d'] products), and g S^-1 = I - reg
(1 - g) P_new needs no inverse of its own, so M_new takes three more products:
O(K d'^3), about seven products per arm, per restore. Float32 error in P and M does
not accumulate: an error in W (or W~) is discounted by gamma per round like the
data, and theta is re-derived from B at every refresh. At gamma = 1 a restore
changes nothing (g = 1, S = I) but re-deriving theta = P B; P then drifts as
LinUCB's A^-1 does.

No pooled form: the replenishment is a shift of V by a multiple of I, which the
pool-coordinate state (Z V^-1 Z^T) cannot represent (what that costs: K
[d', d'] matrices P and M per learner even where a pool is narrower). The
deferred form's buffer holds one block's steps only, so every refresh applies it
before the replenishment.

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
from mjx_bite.bandits.pending_steps import Pending, empty, flush, now_products

EXACT = jax.lax.Precision.HIGHEST  # small products; never TF32 on the statistics
UPDATE_FORMS = ("auto", "set", "deferred")
# "auto" defers from this augmented width d' up. Learner-steps/s x LinUCB's on the
# 2-core CPU, T = 512 (refreshes and restores live), interleaved in one process:
# set 0.50x, deferred 0.32x at d = 32 (L = 256); set 0.54x, deferred 0.47x at
# d = 128 (L = 64, CPU s); set 0.43x, deferred 0.42x at d = 256 (L = 16, CPU s)
# (docs/drift_learners.md). The deferred form's rounds are the cheaper ones (at
# d = 128 about 0.65x LinUCB's time), but its flush contracts every slot with
# every arm's mask (K R d'^2 per matrix) every 64 rounds.
DEFER_FROM_WIDTH = 256


class DLinUCBState(NamedTuple):
    """State of one D-LinUCB learner in the frame of the last refresh."""

    a_inv: jax.Array  # [K, d', d'] float32 P_0 = W^-1 at the refresh (V = gamma^j W)
    cov: jax.Array  # [K, d', d'] float32 M_0 = W^-1 W~ W^-1 = V^-1 V~ V^-1, ditto
    theta: jax.Array  # [K, d'] float32 W^-1 B now, kept incrementally
    b: jax.Array  # [K, d'] float32 B now (b = gamma^j B), theta's source at refresh
    pending: Pending | None  # the steps since the refresh (deferred form only)
    count: jax.Array  # [K] int32 pulls per arm
    steps: jax.Array  # [] int32 rounds j since the frame's anchor (the last restore)
    filled: jax.Array  # [] int32 slots of `pending` in use (0 in the set form)


def cov_correction(
    u: jax.Array, m: jax.Array, x: jax.Array, scale: jax.Array
) -> jax.Array:
    """M' - M [d', d'] of the played arm after the rank-1 step (weights w, w^2).

    Args:
      u: [d'] P x.
      m: [d'] M x.
      x: [d'] context.
      scale: [] c = w / (1 + w x.u).

    Returns:
      [d', d'] c^2 (1 + x.m) u u^T - c (u m^T + m u^T), exactly symmetric
      (u_i m_j + m_i u_j is the same float sum as u_j m_i + m_j u_i); it needs
      no block of M, so the set form adds it in place.
    """
    cross = jnp.outer(u, m)
    fresh = (scale * scale * (1.0 + jnp.dot(x, m))) * jnp.outer(u, u)
    return fresh - scale * (cross + cross.T)


def replenished(
    a_inv: jax.Array, cov: jax.Array, b: jax.Array, decay: jax.Array, reg: jax.Array
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(P, M, theta) after W <- g W + reg (1 - g) I, W~ <- g^2 W~ + reg (1 - g^2) I.

    Args:
      a_inv: [..., d', d'] P = W^-1 (one arm, or all K at once).
      cov: [..., d', d'] M of those arms.
      b: [..., d'] B of those arms, already rescaled by g (the new frame's B).
      decay: [] g = gamma^j in (0, 1].
      reg: [] the regulariser.

    Returns:
      The new P [..., d', d'], M (both exactly symmetrised) and theta [..., d'].
    """
    reg = jnp.asarray(reg, jnp.float32)
    decay = jnp.asarray(decay, jnp.float32)
    a_new = discount.shifted_inverse(a_inv, decay, reg)  # (g W + reg (1 - g) I)^-1
    # g S^-1 = g P_new W = I - reg (1 - g) P_new (from P_new (g W + c I) = I), so
    # g^2 S^-1 M S^-1 needs no inverse of S
    eye = jnp.broadcast_to(jnp.eye(a_inv.shape[-1], dtype=jnp.float32), a_inv.shape)
    lift = eye - (reg * (1.0 - decay)) * a_new
    two = jnp.matmul(jnp.matmul(lift, cov, precision=EXACT), lift, precision=EXACT)
    fresh = jnp.matmul(a_new, a_new, precision=EXACT)
    cov_new = two + (reg * (1.0 - decay * decay)) * fresh
    cov_new = 0.5 * (cov_new + jnp.swapaxes(cov_new, -1, -2))
    return a_new, cov_new, jnp.einsum("...ij,...j->...i", a_new, b)


def make_dlinucb(
    num_arms: int,
    dim: int,
    *,
    bias: bool = True,
    restore_every: int = discount.DEFAULT_RESTORE_EVERY,
    flush_every: int = discount.DEFAULT_FLUSH_EVERY,
    update_form: str = "set",
) -> Bandit:
    """Makes a D-LinUCB learner (reads alpha, reg and gamma).

    Args:
      num_arms: K.
      dim: raw context width d.
      bias: prepend a constant-1 feature.
      restore_every: R, the rounds between restores (`Bandit.restore`, which
        the runner calls every R rounds): the regulariser is replenished there.
      flush_every: B, the deferred form's buffer (the most rounds between
        refreshes, which apply it: the runner's cap); min(B, R) slots.
      update_form: how a step reaches P and M (the same learner up to float32
        rounding). "set" adds each step to the played arm's P and M; at
        gamma = 1 it makes LinUCB's decisions bitwise. "deferred" leaves P_0
        and M_0 as they were at the refresh and keeps the block's steps in a
        buffer of R slots that `select` and `update` account for exactly, and
        `refresh` applies in bulk, so a step reads the K matrices M once (plus
        P_0 of the played arm and the buffer) and writes none; code that calls
        `update` itself must then refresh at least every R updates (one more
        turns the scores into NaN). "auto": "deferred" for
        d' >= DEFER_FROM_WIDTH, else "set"; what `bandits.make_for_runner`
        (sweeps, replay, protocol) asks for.

    Returns:
      A Bandit.
    """
    restore_every = discount.check_block_length(restore_every)
    slots = min(discount.check_block_length(flush_every, "flush_every"), restore_every)
    if update_form not in UPDATE_FORMS:
        raise ValueError(
            f"update_form must be one of {UPDATE_FORMS}, got {update_form!r}"
        )
    width = dim + int(bias)
    if update_form == "auto":
        update_form = "deferred" if width >= DEFER_FROM_WIDTH else "set"
    is_deferred = update_form == "deferred"

    def init(hp: Hyper, prior: Prior | None = None) -> DLinUCBState:
        first, _ = ridge.start(num_arms, width, hp, prior)
        return DLinUCBState(
            **first,  # a_inv, b, theta
            cov=first["a_inv"],  # W~ = W at t = 0 (both weigh earlier data 1): M = W^-1
            pending=empty(slots, width) if is_deferred else None,
            count=jnp.zeros((num_arms,), jnp.int32),
            steps=jnp.zeros((), jnp.int32),
            filled=jnp.zeros((), jnp.int32),
        )

    def _products(state: DLinUCBState, x: jax.Array) -> tuple[jax.Array, jax.Array]:
        """(M_now x [K, d'], the buffer's coefficients on u_j for P_now x [R])."""
        if is_deferred:
            m_now, on_m, _ = now_products(state.cov, state.pending, x)
            return m_now, on_m
        return jnp.einsum("kij,j->ki", state.cov, x), jnp.zeros((0,), jnp.float32)

    def select(
        key: jax.Array, state: DLinUCBState, x: jax.Array, hp: Hyper
    ) -> tuple[jax.Array, jax.Array]:
        del key  # deterministic
        x = augment(x, bias)
        m_now = _products(state, x)[0]  # the one pass over [K, d', d']
        width_sq = jnp.maximum(jnp.einsum("kj,j->k", m_now, x), 0.0)
        # at gamma = 1, M = P and m = A^-1 x: LinUCB's mean b.u (in the set form
        # bitwise, as M stays P bitwise there)
        mean = jnp.where(
            jnp.asarray(hp.gamma, jnp.float32) < 1.0,
            jnp.einsum("kj,j->k", state.theta, x),
            jnp.einsum("kj,kj->k", state.b, m_now),
        )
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
        action = jnp.asarray(action, jnp.int32)
        weight, steps = discount.round_weight(hp.gamma, state.steps)
        discounted = jnp.asarray(hp.gamma, jnp.float32) < 1.0
        m_now, on_m = _products(state, x)  # select's (XLA merges them)
        m = m_now[action]
        u = state.a_inv[action] @ x  # the played arm's P only
        if is_deferred:  # P_now x = P_0 x - sum_j c_j (u_j.x) u_j over its steps
            mine = jnp.where(state.pending.arm == action, on_m, 0.0)  # [R]
            u = u - jnp.dot(mine, state.pending.u, precision=EXACT)
        else:  # at gamma = 1 (M = P) select's product, as LinUCB's
            u = jnp.where(discounted, u, m)
        scale = weight / (1.0 + weight * jnp.dot(x, u))
        loss = jnp.asarray(loss, jnp.float32)
        innovation = loss - jnp.dot(x, state.theta[action])
        new = state._replace(
            theta=state.theta.at[action].add((scale * innovation) * u),
            b=state.b.at[action].add((weight * loss) * x),
            count=state.count.at[action].add(1),
            steps=steps,
        )
        if not is_deferred:
            # added in place: the steps need u, m and x only, not the old blocks
            a_step = ridge.rank_one_correction(u, x, weight)
            cov_step = jnp.where(discounted, cov_correction(u, m, x, scale), a_step)
            return new._replace(  # at gamma = 1, W~ = W: M stays P bitwise
                a_inv=state.a_inv.at[action].add(a_step),
                cov=state.cov.at[action].add(cov_step),
            )
        # B steps without a refresh: the extra one poisons the scores (NaN)
        # instead of dropping a step silently
        scale = jnp.where(state.filled < slots, scale, jnp.nan)
        slot = jnp.minimum(state.filled, slots - 1)
        pending = state.pending
        return new._replace(
            filled=state.filled + 1,
            pending=Pending(
                u=pending.u.at[slot].set(u),
                m=pending.m.at[slot].set(m),
                scale=pending.scale.at[slot].set(scale),
                fresh=pending.fresh.at[slot].set(scale * scale * (1.0 + x @ m)),
                arm=pending.arm.at[slot].set(action),
            ),
        )

    def refresh(state: DLinUCBState, hp: Hyper) -> DLinUCBState:
        """Applies the buffer (deferred form) and re-derives theta = P B."""
        del hp  # the frame stays: nothing is discounted or replenished here
        a_now, cov_now = (state.a_inv, state.cov)
        if is_deferred:
            a_now, cov_now = flush(state.a_inv, state.cov, state.pending)
        return state._replace(
            a_inv=a_now,
            cov=cov_now,
            theta=jnp.einsum("kij,kj->ki", a_now, state.b),
            pending=empty(slots, width) if is_deferred else None,
            filled=jnp.zeros_like(state.filled),
        )

    def restore(state: DLinUCBState, hp: Hyper) -> DLinUCBState:
        """A refresh, then the frame moved to now and the regulariser replenished."""
        state = refresh(state, hp)
        gamma = jnp.asarray(hp.gamma, jnp.float32)
        decay = jnp.power(gamma, state.steps.astype(jnp.float32))
        b = decay * state.b
        a_inv, cov, theta = replenished(state.a_inv, state.cov, b, decay, hp.reg)
        keep = gamma >= 1.0  # nothing to replenish: P and M as they are
        return state._replace(
            a_inv=jnp.where(keep, state.a_inv, a_inv),
            cov=jnp.where(keep, state.cov, cov),
            theta=jnp.where(keep, state.theta, theta),
            b=b,
            steps=jnp.zeros_like(state.steps),
        )

    def theta(state: DLinUCBState) -> jax.Array:
        return state.theta

    options = dict(
        bias=bias,
        restore_every=restore_every,
        flush_every=slots,
        update_form=update_form,
    )
    return Bandit(
        "dlinucb", num_arms, dim, init, select, update, refresh, theta,
        max_refresh_every=slots if is_deferred else None,
        options=tuple(sorted(options.items())),
        restore=restore, restore_every=restore_every,
    )  # fmt: skip
