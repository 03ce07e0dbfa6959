"""Disjoint LinUCB in loss form: argmin_a theta_a.x - alpha * sqrt(x^T A_a^-1 x).

References:
  Li, Chu, Langford, Schapire. "A Contextual-Bandit Approach to Personalized News
  Article Recommendation", WWW 2010.
  Gordon et al. "Adaptive Robot-Assisted Feeding: An Online Learning Framework for
  Acquiring Previously-Unseen Food Items", IROS 2020 (loss form, warm start).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from mjx_bite.bandits import deferred, ridge
from mjx_bite.bandits.base import Bandit, Hyper, Prior, augment
from mjx_bite.bandits.prior import scaled_prior, unplayed_override


class LinUCBState(NamedTuple):
    """State of one LinUCB learner (d' = d + 1 with the bias feature)."""

    a_inv: jax.Array  # [K, d', d'] float32 per-arm inverse design matrix
    b: jax.Array  # [K, d'] float32 per-arm sum of c x (plus the prior's)
    gram: jax.Array | None  # [K, d', d'] float32 A itself, only with refactor=True
    count: jax.Array  # [K] int32 pulls per arm
    pending: deferred.Pending | None = None  # update_form="deferred" only
    # [K, d'] float32 a "published" prior's fit, scoring arms not yet played
    # (with the width of I / reg); None for other priors
    theta0: jax.Array | None = None


UPDATE_FORMS = ("auto", "set", "add", "deferred")
# "auto" defers from this augmented width d' up. Learner-steps/s of deferred over
# set on the 2-core CPU (bench_bandits, L = 64, T = 64, same run): 0.90x at d = 128,
# 1.06x at 256, 1.32x at 512; 1.56x at d = 2048 (L = 4).
DEFER_FROM_WIDTH = 256


def make_linucb(
    num_arms: int,
    dim: int,
    *,
    bias: bool = True,
    refactor: bool = False,
    update_form: str = "set",
    deferred_slots: int = 32,
) -> Bandit:
    """Makes a LinUCB learner.

    The estimate theta_a = A_a^-1 b_a is never stored: with u_a = A_a^-1 x, the
    score is b_a.u_a - alpha * sqrt(x.u_a) (A^-1 is symmetric), so a step reads the
    K inverses once, and there is no separate theta to drift. `update` recomputes
    the same product A^-1 x, which XLA merges with the one in `select` when both
    run in one program (the runner's scan body).

    Args:
      num_arms: K.
      dim: raw context width d.
      bias: prepend a constant-1 feature (as in the published system).
      refactor: also store A and re-factorise A^-1 from it at each refresh.
      update_form: how the chosen arm's inverse is written back (the same
        learner up to float32 rounding, different memory traffic). "auto":
        "deferred" for d' >= DEFER_FROM_WIDTH without refactor, else "set";
        what `bandits.make_for_runner` (sweeps, replay, protocol) asks for.
        "set" gathers the old [d', d'] block,
        downdates it and scatters it back; "add" scatter-adds the rank-1
        correction, which needs only u and x (`ridge.downdate_arm`);
        "deferred" leaves the inverses as they are for up to `deferred_slots`
        rounds, keeps the corrections in a buffer that `select` accounts for
        exactly, and applies them in bulk at `refresh` (bandits/deferred.py), so
        a step reads the inverses once and writes none. The runner refreshes at
        least every `deferred_slots` rounds (`Bandit.max_refresh_every`); code
        that calls `update` itself must do the same.
      deferred_slots: M, the buffer length of update_form="deferred".

    Returns:
      A Bandit.
    """
    if update_form not in UPDATE_FORMS:
        raise ValueError(
            f"update_form must be one of {UPDATE_FORMS}, got {update_form!r}"
        )
    if update_form == "auto":
        wide = dim + int(bias) >= DEFER_FROM_WIDTH
        update_form = "deferred" if wide and not refactor else "set"
    if update_form == "deferred" and refactor:
        raise ValueError(
            "update_form='deferred' re-applies its corrections at every refresh; "
            "refactor=True would re-factorise every deferred_slots rounds: use "
            "update_form='set' with refactor"
        )
    if update_form == "deferred" and not (
        isinstance(deferred_slots, int) and deferred_slots >= 1
    ):
        raise ValueError(f"deferred_slots must be an int >= 1, got {deferred_slots!r}")
    width = dim + int(bias)
    is_deferred = update_form == "deferred"

    def init(hp: Hyper, prior: Prior | None = None) -> LinUCBState:
        prior = scaled_prior(prior, hp.strength)
        a_inv, b, gram = ridge.initial_statistics(num_arms, width, hp.reg, prior)
        return LinUCBState(
            a_inv=a_inv,
            b=b,
            gram=gram if refactor else None,
            count=jnp.zeros((num_arms,), jnp.int32),
            pending=deferred.empty(deferred_slots, width) if is_deferred else None,
            theta0=ridge.prior_fit(num_arms, width, prior),
        )

    def _products(state: LinUCBState, x: jax.Array) -> jax.Array:
        u = jnp.einsum("kij,j->ki", state.a_inv, x)  # [K, d'] u_a = A_a^-1 x
        if is_deferred:  # the inverses lag; the buffer holds the difference
            u = deferred.corrected_products(u, state.pending, x, num_arms)
        return u

    def select(
        key: jax.Array, state: LinUCBState, x: jax.Array, hp: Hyper
    ) -> tuple[jax.Array, jax.Array]:
        del key  # deterministic
        x = augment(x, bias)
        u = _products(state, x)
        mean = jnp.einsum("kj,kj->k", state.b, u)
        width_sq = jnp.maximum(jnp.einsum("kj,j->k", u, x), 0.0)
        if state.theta0 is not None:  # unplayed arms: the prior's fit, I / reg
            cold = jnp.dot(x, x) / jnp.asarray(hp.reg, jnp.float32)
            mean, width_sq = unplayed_override(
                state.count, mean, width_sq, state.theta0 @ x, cold
            )
        score = mean - jnp.asarray(hp.alpha, jnp.float32) * jnp.sqrt(width_sq)
        action = jnp.argmin(score).astype(jnp.int32)  # first minimum: lowest index
        return action, jnp.float32(1.0)

    def update(
        state: LinUCBState,
        x: jax.Array,
        action: jax.Array,
        loss: jax.Array,
        prob: jax.Array,
        hp: Hyper,
    ) -> LinUCBState:
        del prob, hp  # LinUCB is deterministic: weight 1
        x = augment(x, bias)
        u = _products(state, x)[action]
        one = jnp.float32(1.0)
        pending = state.pending
        if is_deferred:
            a_inv, pending = state.a_inv, deferred.push(pending, u, x, action, one)
        elif update_form == "add":
            a_inv = ridge.downdate_arm(state.a_inv, action, u, x, one)
        else:
            a_inv = state.a_inv.at[action].set(
                ridge.downdate(state.a_inv[action], u, x, one)
            )
        loss = jnp.asarray(loss, jnp.float32)
        b = state.b.at[action].add(loss * x)
        gram = state.gram
        if refactor:
            gram = gram.at[action].add(jnp.outer(x, x))
        count = state.count.at[action].add(1)
        return LinUCBState(a_inv, b, gram, count, pending, state.theta0)

    def refresh(state: LinUCBState, hp: Hyper) -> LinUCBState:
        del hp
        if is_deferred:
            a_inv, pending = deferred.flush(state.a_inv, state.pending)
            return state._replace(a_inv=a_inv, pending=pending)
        if not refactor:
            return state
        return state._replace(a_inv=jax.vmap(ridge.invert_spd)(state.gram))

    def theta(state: LinUCBState) -> jax.Array:
        a_inv = state.a_inv
        if is_deferred:  # with the buffered corrections applied
            a_inv = deferred.flush(a_inv, state.pending)[0]
        theta = jnp.einsum("kij,kj->ki", a_inv, state.b)
        if state.theta0 is not None:  # what select scores with
            theta = jnp.where((state.count == 0)[:, None], state.theta0, theta)
        return theta

    options = dict(bias=bias, refactor=refactor, update_form=update_form)
    if is_deferred:
        options["deferred_slots"] = deferred_slots
    return Bandit(
        "linucb", num_arms, dim, init, select, update, refresh, theta,
        max_refresh_every=deferred_slots if is_deferred else None,
        options=tuple(sorted(options.items())),
    )  # fmt: skip
