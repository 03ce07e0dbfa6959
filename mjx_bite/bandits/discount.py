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

    W <- gamma^j W + reg (1 - gamma^j) I   (W^-1 by `shifted_inverse`),

so reg_t = reg gamma^(t - t0) stays in [reg gamma^R, reg] between restores at
most R rounds apart (`restore_every`; the runner calls `Bandit.restore`),
the weights gamma^-j stay <= gamma^-R, and float32 keeps its accuracy. R = 1 is
the paper's recursion exactly; gamma = 1 leaves the statistics untouched (the
learners then equal LinUCB / epsilon-greedy decision for decision). Cost: a round
as LinUCB's; a restore about three batched [d', d'] products per arm for W^-1
(blocked Woodbury updates and one Newton step, `shifted_inverse`), O(K d'^3),
amortised over the R rounds. Neither learner stores W: the shift is computed
from W^-1 alone (dlinucb also needs M, dlinucb.py).

References:
  Russac, Vernade and Cappe. "Weighted Linear Bandits for Non-Stationary
  Environments", NeurIPS 2019 (D-LinUCB; Algorithm 1 and Theorem 1).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

EXACT = jax.lax.Precision.HIGHEST  # never TF32 on the statistics
DEFAULT_RESTORE_EVERY = 64  # R: rounds between replenishments (`make`'s default)
DEFAULT_FLUSH_EVERY = 64  # B: the deferred form's buffer (dlinucb)
# The runner's learners (bandits.make_for_runner) restore every R rounds for the
# longest R <= LONGEST_RESTORE (a power of two) that keeps the regulariser above
# MIN_FLOOR * reg, i.e. gamma^R >= MIN_FLOOR for the smallest gamma of the
# learners sharing the program: the frame's weights then stay <= 1 / MIN_FLOOR
# and float32 keeps its accuracy. A restore costs about seven [d', d'] products
# per arm, a round about a LinUCB round, so a long R is what keeps the learners
# near LinUCB's speed (scripts/bench_bandits.py).
LONGEST_RESTORE = 256
MIN_FLOOR = 1e-3


def restore_every_for(gamma_min: float) -> int:
    """The longest power of two R <= LONGEST_RESTORE with gamma_min^R >= MIN_FLOOR.

    Examples: gamma 0.9 -> 64, 0.95 -> 128, 0.98 -> 256, 1 -> 256.
    """
    gamma_min = float(gamma_min)
    if not 0.0 < gamma_min <= 1.0:
        raise ValueError(f"gamma must lie in (0, 1], got {gamma_min!r}")
    rounds = LONGEST_RESTORE
    while rounds > 1 and gamma_min**rounds < MIN_FLOOR:
        rounds //= 2
    return rounds


def check_floor(gamma_min: float, restore_every: int) -> None:
    """Rejects a restore period that lets the regulariser decay below MIN_FLOOR."""
    if float(gamma_min) ** restore_every < MIN_FLOOR:
        raise ValueError(
            f"restore_every={restore_every} with gamma={gamma_min:g}: the "
            f"regulariser would decay to {gamma_min**restore_every:.2g} of reg between "
            f"restores (below {MIN_FLOOR:g}, beyond float32's accuracy); use "
            f"restore_every <= {restore_every_for(gamma_min)} or leave it unset"
        )


def check_block_length(value: int, name: str = "restore_every") -> int:
    """Validates a static block length (R = restore_every, B = flush_every)."""
    if not (isinstance(value, int) and value >= 1):
        raise ValueError(f"{name} must be an int >= 1, got {value!r}")
    return value


def round_weight(gamma: jax.Array, steps: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(gamma^-(j+1) [] float32, j + 1): the frame weight of this round's data.

    Args:
      gamma: [] discount in (0, 1].
      steps: [] int32 rounds j since the anchor (before this round).
    """
    steps = steps + 1
    gamma = jnp.asarray(gamma, jnp.float32)
    return jnp.power(gamma, -steps.astype(jnp.float32)), steps


# the most Newton-Schulz steps (g = gamma^j so small that the bound is vacuous)
MAX_NEWTON_STEPS = 40


def shift_inverse(a_inv: jax.Array, decay: jax.Array, reg: jax.Array) -> jax.Array:
    """S^-1 for S = g I + reg (1 - g) P, P = W^-1 with W >= reg I: matmuls only.

    `shifted_inverse` calls it on the small diagonal blocks of its Woodbury
    updates (at the full width it would take 2 n products: 8 at g = 0.274).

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


# the replenishment adds reg (1 - g) I in blocks of about this many coordinates
WOODBURY_BLOCK = 32


def shifted_inverse(a_inv: jax.Array, decay: jax.Array, reg: jax.Array) -> jax.Array:
    """(g W + c I)^-1 from P = W^-1 (c = reg (1 - g)): blocked Woodbury updates.

    Adding c I = c sum_b E_b E_b^T (E_b: the columns of I in block b of about
    WOODBURY_BLOCK coordinates) one block at a time, starting from Q = P / g:

        Q <- Q - Q_b (I / c + Q_bb)^-1 Q_b^T,   Q_b = Q[:, b], Q_bb = Q[b, b].

    Each block reads columns and a principal block of Q, no product with E, so
    the updates cost about one [d', d'] product (d'^3 multiply-adds in rank-|b|
    updates), and with the Newton step below about three, instead of the
    Newton-Schulz iteration's 2 n + 1 products (9 at g = 0.274).
    The small [|b|, |b|] systems are well conditioned: c Q_bb <= (1 - g) / g, so
    g (I + c Q_bb) has its eigenvalues in [g, 1], which is `shift_inverse`'s
    setting (with g Q_bb <= P_bb <= I / reg in place of P).

    Args:
      a_inv: [..., d', d'] P, with W >= reg I.
      decay: [] g in (0, 1] (at g = 1, c = 0 and P comes back unchanged).
      reg: [] the regulariser.

    Returns:
      [..., d', d'] the inverse of g W + reg (1 - g) I, exactly symmetrised.
    """
    decay = jnp.asarray(decay, jnp.float32)
    reg = jnp.asarray(reg, jnp.float32)
    shift = reg * (1.0 - decay)
    width = a_inv.shape[-1]
    blocks = -(-width // WOODBURY_BLOCK)
    edges = [round(i * width / blocks) for i in range(blocks + 1)]
    # multiplications by one reciprocal: a division by a broadcast scalar may be
    # rewritten differently under vmap, and the learners must not depend on it
    inv_decay = 1.0 / decay
    q = a_inv * inv_decay
    for lo, hi in zip(edges[:-1], edges[1:]):  # static: a handful of blocks
        cols = q[..., :, lo:hi]  # [..., d', |b|]
        # (I / c + Q_bb)^-1 = c g (g I + reg (1 - g) g Q_bb)^-1
        small = shift_inverse(decay * q[..., lo:hi, lo:hi], decay, reg)
        small = (shift * decay) * small
        gain = jnp.matmul(cols, small, precision=EXACT)  # [..., d', |b|]
        q = q - jnp.matmul(gain, jnp.swapaxes(cols, -1, -2), precision=EXACT)
    q = 0.5 * (q + jnp.swapaxes(q, -1, -2))
    # The updates subtract from Q = P / g, whose directions without data are 1 / g
    # times their result: they lose log10(1 / g) digits. One Newton step on the
    # product form X S = P (S = g I + c P, S^-1 = (I - c X) / g) takes them back
    # to an error of order cond(S) eps, as `shift_inverse` has (two products).
    residual = a_inv - decay * q - shift * jnp.matmul(q, a_inv, precision=EXACT)
    eye = jnp.broadcast_to(jnp.eye(width, dtype=jnp.float32), q.shape)
    lift = (eye - shift * q) * inv_decay
    q = q + jnp.matmul(residual, lift, precision=EXACT)
    return 0.5 * (q + jnp.swapaxes(q, -1, -2))


def reanchor(
    a_inv: jax.Array,
    b: jax.Array,
    gamma: jax.Array,
    reg: jax.Array,
    steps: jax.Array,
) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Moves the frame to now and replenishes the regulariser.

    Args:
      a_inv: [K, d', d'] W^-1.
      b: [K, d'] B.
      gamma, reg: [] hyperparameters.
      steps: [] int32 rounds j since the anchor.

    Returns:
      (a_inv, b, decay): the re-anchored W^-1 and B, and gamma^j [].
      At gamma = 1 the inverse is kept as it is (nothing changed).
    """
    gamma = jnp.asarray(gamma, jnp.float32)
    decay = jnp.power(gamma, steps.astype(jnp.float32))
    fresh = shifted_inverse(a_inv, decay, reg)  # (g W + reg (1 - g) I)^-1
    return jnp.where(gamma < 1.0, fresh, a_inv), decay * b, decay
