"""Discounted ridge statistics in a rescaled frame: one rank-1 update per round.

The discounted learners (dlinucb, degreedy) weigh the observation of round s by
gamma^(t - s) at round t, for every arm (time passes for the arms not played):

    V_a(t) = reg_t * I + sum_{s <= t, a_s = a} gamma^(t - s) w_s x_s x_s^T
    b_a(t) =             sum_{s <= t, a_s = a} gamma^(t - s) w_s c_s x_s

(w_s = 1, or 1/p for importance-weighted epsilon-greedy). Discounting every arm's
V_a^-1 each round would rewrite all K inverses per round, so the statistics are
kept in a frame anchored at the last refresh t0: with j = t - t0,

    V_a = gamma^j W_a,   b_a = gamma^j B_a,   W_a^-1 kept with Sherman-Morrison,

and round t adds gamma^-j w x x^T to W of the played arm alone. Every estimate the
learners use is invariant under this common scale (theta = V^-1 b = W^-1 B, and
D-LinUCB's V^-1 V~ V^-1 with V~ = gamma^2j W~), so a round is one rank-1 update
of one arm, as in LinUCB, and nothing is written for the other arms.

The regulariser. Russac et al. keep reg_t = reg constant (their recursion adds
(1 - gamma) reg I every round). No rank-1 scheme can: in the rescaled frame the
prior would have to grow by a multiple of I every round, and shifting an inverse
by a multiple of I needs its spectrum (the published code calls pinv every round
and says Sherman-Morrison cannot be used). Dropping the replenishment (the naive
discount of A^-1) lets reg_t = reg gamma^t vanish: V loses its floor, its
condition number grows like gamma^-t and float32 breaks within a few hundred
rounds at gamma = 0.95. Here the prior decays with the data inside a block and is
replenished in one lump at each refresh,

    W <- gamma^j W + reg (1 - gamma^j) I,   W^-1 <- S^-1 W^-1 (`shift_inverse`),

so reg_t = reg gamma^(t - t0) stays in [reg gamma^R, reg] for refresh blocks of
at most R rounds (`restore_every`, the runner's cap via Bandit.max_refresh_every),
the weights gamma^-j stay <= gamma^-R, and float32 keeps its accuracy. R = 1 is
the paper's recursion exactly; gamma = 1 leaves the statistics untouched (the
learners then equal LinUCB / epsilon-greedy decision for decision). Cost: a round
as LinUCB's; a refresh a few batched [d', d'] products per arm, O(K d'^3), to be
amortised over the block (see `shift_inverse` for why products, not Cholesky).
degreedy stores W itself (one more [K, d', d'] array) because its
replenishment needs it; dlinucb replenishes from W^-1 and M alone (dlinucb.py).

References:
  Russac, Vernade and Cappe. "Weighted Linear Bandits for Non-Stationary
  Environments", NeurIPS 2019 (D-LinUCB; Algorithm 1 and Theorem 1).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

EXACT = jax.lax.Precision.HIGHEST  # never TF32 on the statistics
DEFAULT_RESTORE_EVERY = 64


def check_restore_every(restore_every: int) -> int:
    """Validates the static block length R of the discounted learners."""
    if not (isinstance(restore_every, int) and restore_every >= 1):
        raise ValueError(f"restore_every must be an int >= 1, got {restore_every!r}")
    return restore_every


def round_weight(gamma: jax.Array, steps: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(gamma^-(j+1) [] float32, j + 1): the frame weight of this round's data.

    Args:
      gamma: [] discount in (0, 1].
      steps: [] int32 rounds j since the anchor (before this round).
    """
    steps = steps + 1
    gamma = jnp.asarray(gamma, jnp.float32)
    return jnp.power(gamma, -steps.astype(jnp.float32)), steps


def replenish(design: jax.Array, reg: jax.Array, decay: jax.Array) -> jax.Array:
    """decay * W + reg (1 - decay) I for W [K, d', d']: the prior back at reg."""
    eye = jnp.eye(design.shape[-1], dtype=jnp.float32)
    reg = jnp.asarray(reg, jnp.float32)
    return decay * design + (reg * (1.0 - decay)) * eye[None]


# the most Newton-Schulz steps (g = gamma^j so small that the bound is vacuous)
MAX_NEWTON_STEPS = 40


def shift_inverse(a_inv: jax.Array, decay: jax.Array, reg: jax.Array) -> jax.Array:
    """S^-1 for S = g I + reg (1 - g) P, P = W^-1 with W >= reg I: matmuls only.

    S's eigenvalues lie in [g, 1], so its condition number is at most 1/g =
    gamma^-j <= gamma^-R. The start X0 = 8 (I - reg (1 - g) P) / (2 a^2 - b^2)
    (a = 1 + g, b = 1 - g) is the linear polynomial in S with the least
    max |1 - s X0(s)| on [g, 1]: e = b^2 / (2 a^2 - b^2) (Chebyshev, T_2).
    Newton-Schulz X <- X (2I - S X) squares that error each step, so
    n = ceil(log2(log(2^-24) / log(e))) steps reach float32 rounding (g = 0.274,
    gamma = 0.98 over 64 rounds: e = 0.19, n = 4); the iteration corrects its own
    rounding, leaving an error of order cond(S) * eps. Every iterate is a
    polynomial in P, so X commutes with P.

    Why not Cholesky: on XLA CPU the batched triangular solves of cho_solve run
    one small matrix after another (at L = 256, K = 6, d' = 33 one refresh took
    8 s, a batched [d', d'] product 4 ms); products are fast on CPU and GPU alike.

    Args:
      a_inv: [..., d', d'] P.
      decay: [] g in (0, 1].
      reg: [] the regulariser.

    Returns:
      [..., d', d'] S^-1 (symmetric up to rounding).
    """
    decay = jnp.asarray(decay, jnp.float32)
    shift = jnp.asarray(reg, jnp.float32) * (1.0 - decay)
    eye = jnp.broadcast_to(jnp.eye(a_inv.shape[-1], dtype=jnp.float32), a_inv.shape)
    a, b = 1.0 + decay, 1.0 - decay
    err = (b * b) / (2.0 * a * a - b * b)  # max |1 - s X0(s)| on [g, 1]
    wanted = jnp.log(jnp.float32(2.0**-24)) / jnp.log(jnp.clip(err, 1e-30, 1 - 1e-7))
    steps = jnp.ceil(jnp.log2(jnp.maximum(wanted, 1.0)))
    steps = jnp.clip(steps, 0, MAX_NEWTON_STEPS).astype(jnp.int32)
    x0 = (8.0 / (2.0 * a * a - b * b)) * (eye - shift * a_inv)

    def newton(_, x):
        sx = decay * x + shift * jnp.matmul(a_inv, x, precision=EXACT)
        return jnp.matmul(x, 2.0 * eye - sx, precision=EXACT)

    x = jax.lax.fori_loop(0, steps, newton, x0)
    return 0.5 * (x + jnp.swapaxes(x, -1, -2))


def reanchor(
    a_inv: jax.Array,
    design: jax.Array,
    b: jax.Array,
    gamma: jax.Array,
    reg: jax.Array,
    steps: jax.Array,
) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """Moves the frame to now and replenishes the regulariser.

    Args:
      a_inv: [K, d', d'] W^-1.
      design: [K, d', d'] W.
      b: [K, d'] B.
      gamma, reg: [] hyperparameters.
      steps: [] int32 rounds j since the anchor.

    Returns:
      (a_inv, design, b, decay): the re-anchored W^-1, W and B, and gamma^j [].
      At gamma = 1 the inverse is kept as it is (nothing changed).
    """
    gamma = jnp.asarray(gamma, jnp.float32)
    decay = jnp.power(gamma, steps.astype(jnp.float32))
    fresh = jnp.matmul(shift_inverse(a_inv, decay, reg), a_inv, precision=EXACT)
    fresh = 0.5 * (fresh + jnp.swapaxes(fresh, -1, -2))  # S^-1 P = (new W)^-1
    design = replenish(design, reg, decay)
    a_inv = jnp.where(gamma < 1.0, fresh, a_inv)
    return a_inv, design, decay * b, decay
