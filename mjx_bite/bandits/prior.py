"""Warm-start statistics from logged data of previously seen foods, and their strength.

Three forms build the statistics of `Prior` (DESIGN.md, Contracts):

- "weighted": every logged row enters its action's statistics with weight 1/p,
  as the learners' own updates do: xx_a = sum x x^T / p, xc_a = sum c x / p.
- "marginal": the same rows, each seen through the bias feature alone (its
  context zeroed): xx_a = (sum 1/p) e0 e0^T, xc_a = (sum c / p) e0. The prior
  says only how often each action fails on the seen foods, which transfers to
  an unseen food whatever its features; it says nothing about which contexts
  favour which action, which is what the seen foods' fit gets wrong on foods
  it has never seen.
- "published": the published system's warm start (Gordon et al., the code of
  personalrobotics/conban_spanet, branch iros), inconsistency included. Its
  estimate theta0 is the unregularised least-squares fit of the rows' doubly
  robust loss vectors l_DR [n, K] on x (every row counts for every arm), while
  its statistics count only the rows whose logged action was a, unweighted:
  xx_a = sum x x^T, xc_a = sum x l_DR[a]. Until arm a is first played, the
  original scores it with theta0_a and the width of A^-1 = I / reg (it ignores
  xx_a); its first play sets A_a = reg I + xx_a + x x^T / p and re-solves, so
  from then on the arm is the ordinary learner started from (xx_a, xc_a). The
  learners here keep A_a^-1 = (reg I + xx_a)^-1 from the start and override an
  unplayed arm's score (`unplayed_override`), which equals the original up to
  float rounding without re-inverting on the first play.

`Hyper.strength` = n rescales a prior so that each arm's statistics weigh as n
attempts: xx_a and xc_a are multiplied by n / weight_a (weight_a: the arm's rows
for "published", the sum of their 1/p for "weighted" and "marginal"); theta0
is not scaled.
n = inf keeps the statistics bitwise (`scaled_prior`).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.bandits.base import Prior

FORMS = ("weighted", "marginal", "published", "none")


def prior_from_data(
    contexts: np.ndarray,
    actions: np.ndarray,
    losses: np.ndarray,
    propensities: np.ndarray | None = None,
    num_arms: int = 6,
    bias: bool = True,
    *,
    form: str = "weighted",
    loss_vectors: np.ndarray | None = None,
) -> Prior | None:
    """Sums logged observations into per-arm ridge statistics (module docstring).

    Accumulates in float64 on the host and returns float32, so that many rows do
    not lose precision before the learner sees them. Everything is validated
    before any arithmetic.

    Args:
      contexts: [n, d] raw contexts (without the bias feature).
      actions: [n] int logged actions in [0, num_arms).
      losses: [n] observed losses ("weighted"; "published" uses loss_vectors).
      propensities: [n] logging probabilities in (0, 1]; None means 1.
        "published" does not weight by them (its l_DR already holds 1/p).
      num_arms: K.
      bias: prepend the constant-1 feature, as the learners do.
      form: "weighted", "marginal", "published" or "none".
      loss_vectors: [n, K] doubly robust loss vectors of the rows (e.g.
        `imputation.impute_dr`); required by "published", refused otherwise.

    Returns:
      "weighted", "marginal": Prior(xx [K, d', d'], xc [K, d'], theta0=None,
        weight [K] the sum of the arm's 1/p); "marginal" is zero off the bias.
      "published": Prior(xx, xc, theta0 [K, d'], weight [K] rows per arm), with
        theta0 the minimum-norm least-squares solution (float64 SVD,
        `np.linalg.lstsq`), so it is defined when d' > n (underdetermined).
      "none": None.
      All arrays float32; d' = d + bias.
    """
    if form not in FORMS:
        raise ValueError(f"prior form must be one of {FORMS}, got {form!r}")
    x, a, c, p = _checked_rows(contexts, actions, losses, propensities, num_arms)
    n = x.shape[0]
    if form == "published":
        lv = None if loss_vectors is None else np.asarray(loss_vectors, np.float64)
        if lv is None or lv.shape != (n, num_arms):
            got = None if lv is None else lv.shape
            raise ValueError(
                f"form 'published' needs loss_vectors [{n}, {num_arms}] (the rows' "
                f"DR loss vectors), got {got}"
            )
        if not np.all(np.isfinite(lv)):
            raise ValueError("loss_vectors must be finite")
    elif loss_vectors is not None:
        raise ValueError(
            f"loss_vectors are used only by form 'published', not {form!r}"
        )
    if form == "none":
        return None
    if form == "marginal":
        if not bias:
            raise ValueError("form 'marginal' needs the bias feature (bias=True)")
        x = np.zeros_like(x)  # every row seen through the bias feature alone
    if bias:
        x = np.concatenate([np.ones((n, 1)), x], axis=1)
    onehot = np.eye(num_arms)[a]  # [n, K]
    if form in ("weighted", "marginal"):
        w = onehot / p[:, None]  # [n, K] weight of each row in each arm
        xx, xc = _weighted_sums(x, a, 1.0 / p, c, num_arms)
        return Prior(
            xx=jnp.asarray(xx, jnp.float32),
            xc=jnp.asarray(xc, jnp.float32),
            weight=jnp.asarray(w.sum(0), jnp.float32),
        )
    # "published": the logged action's rows, unweighted; the fit over all rows
    xx, xc = _arm_sums(x, onehot, lv)
    theta0 = np.linalg.lstsq(x, lv, rcond=None)[0].T  # [K, d'] minimum norm
    return Prior(
        xx=jnp.asarray(xx, jnp.float32),
        xc=jnp.asarray(xc, jnp.float32),
        theta0=jnp.asarray(theta0, jnp.float32),
        weight=jnp.asarray(onehot.sum(0), jnp.float32),
    )


def _weighted_sums(
    x: np.ndarray, a: np.ndarray, w: np.ndarray, c: np.ndarray, num_arms: int
) -> tuple[np.ndarray, np.ndarray]:
    """The "weighted" form's sums, float64 and bitwise those of its original einsum.

    xx_k = sum_n [a_n = k] (w_n x_n) x_n^T and xc_k = sum_n [a_n = k] (w_n c_n) x_n,
    as `np.einsum("nk,ni,nj->kij", onehot * w, x, x)` (and "nk,n,ni->ki") computed
    them: one product per term, summed row after row in the rows' order. The
    einsum also visits every other arm's rows, whose terms are exact zeros, so
    the sums skip them (K times less work). Where every term w x_i x_j is exact
    in float64 (contexts that are float32 values and weights of <= 5 significant
    bits, as the uniform logging policy's 1/p = K is), `_sequential_xx` sums the
    same order on XLA, where a fused multiply-add cannot change an exact term;
    otherwise a per-arm einsum does (docs/prior_sums.md).

    Args:
      x: [n, d'] contexts (bias included); a: [n] arms; w: [n] weights 1/p;
      c: [n] losses; num_arms: K.

    Returns:
      (xx [K, d', d'], xc [K, d']) float64.
    """
    width = x.shape[1]
    xc = np.zeros((num_arms, width))
    for k in range(num_arms):  # K small sums over n rows: cheap beside xx
        rows = a == k
        xc[k] = np.einsum("n,n,ni->i", w[rows], c[rows], x[rows])
    mantissa = np.frexp(w)[0] * 32.0
    if np.all(x == x.astype(np.float32)) and np.all(mantissa == np.round(mantissa)):
        with jax.enable_x64(True):
            xx = _sequential_xx(
                jnp.asarray(w[:, None] * x), jnp.asarray(x), jnp.asarray(a), num_arms
            )
            return np.asarray(xx), xc
    xx = np.zeros((num_arms, width, width))
    for k in range(num_arms):
        rows = a == k
        xx[k] = np.einsum("n,ni,nj->ij", w[rows], x[rows], x[rows])
    return xx, xc


_BLOCK = 32  # rows of xx per scan: the [K, 32, d'] accumulator stays in cache
_GROUPS = 8  # row-block groups; group g sums only the columns from its first row


@functools.partial(jax.jit, static_argnums=(3,))
def _sequential_xx(
    wx: jax.Array, x: jax.Array, a: jax.Array, num_arms: int
) -> jax.Array:
    """xx_k = sum_n [a_n = k] wx_n x_n^T, term by term in row order (float64).

    Blocks of _BLOCK rows of xx are summed one after another, each by a scan over
    the n rows, so the accumulator stays in cache; there is no reordering. xx is
    symmetric bit for bit (each term w x_i x_j is exact, so (i, j) and (j, i)
    add the same numbers in the same order): the blocks of row group g sum
    only the columns from the group's first row on, and the entries left of
    them are the mirror of ones summed (about 0.56 of the work at 8 groups).

    Args:
      wx: [n, d'] weighted rows; x: [n, d'] rows; a: [n] arms; num_arms: K.

    Returns:
      [K, d', d'].
    """
    n, width = x.shape
    blocks = -(-width // _BLOCK)
    wx = jnp.pad(wx, ((0, 0), (0, blocks * _BLOCK - width)))
    wx = wx.reshape(n, blocks, _BLOCK).transpose(1, 0, 2)  # [blocks, n, B]

    def block(wxb, xs):
        def step(acc, r):
            term = wxb[r][:, None] * xs[r][None, :]  # [B, columns]
            cur = jax.lax.dynamic_index_in_dim(acc, a[r], 0, keepdims=False)
            return jax.lax.dynamic_update_index_in_dim(acc, cur + term, a[r], 0), None

        zero = jnp.zeros((num_arms, _BLOCK, xs.shape[1]), x.dtype)
        return jax.lax.scan(step, zero, jnp.arange(n))[0]

    per = -(-blocks // _GROUPS)
    upper = jnp.zeros((num_arms, blocks * _BLOCK, width), x.dtype)
    first = np.zeros(blocks * _BLOCK, np.int64)  # first summed column of each row
    for lo in range(0, blocks, per):
        hi, col = min(lo + per, blocks), lo * _BLOCK
        out = jax.lax.map(lambda wxb, c=col: block(wxb, x[:, c:]), wx[lo:hi])
        rows = out.transpose(1, 0, 2, 3).reshape(num_arms, (hi - lo) * _BLOCK, -1)
        upper = upper.at[:, lo * _BLOCK : hi * _BLOCK, col:].set(rows)
        first[lo * _BLOCK : hi * _BLOCK] = col
    upper = upper[:, :width]
    summed = np.arange(width)[None, :] >= first[:width, None]  # [d', d']
    return jnp.where(summed[None], upper, jnp.swapaxes(upper, 1, 2))


def _arm_sums(
    x: np.ndarray, w: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per-arm weighted sums (xx [K, d', d'], xc [K, d']), float64.

    xx_k = sum_n w[n, k] x_n x_n^T and xc_k = sum_n w[n, k] c[n, k] x_n, with x
    [n, d'], w [n, K] and c [n, K]: one batched BLAS product over a one-hot
    weighting (scripts/bench_prior.py times it against the einsum).
    """
    xw = w.T[:, :, None] * x[None]  # [K, n, d'] rows weighted for each arm
    return np.matmul(xw.transpose(0, 2, 1), x), (w * c).T @ x


def _checked_rows(contexts, actions, losses, propensities, num_arms):
    """Validated (x [n, d], a [n], c [n], p [n]) as float64 / int arrays."""
    if not (isinstance(num_arms, int | np.integer) and num_arms >= 1):
        raise ValueError(f"num_arms must be a positive integer, got {num_arms!r}")
    x = np.asarray(contexts, np.float64)
    a = np.asarray(actions)
    c = np.asarray(losses, np.float64)
    n = x.shape[0] if x.ndim == 2 else -1
    if x.ndim != 2:
        raise ValueError(f"contexts must be [n, d], got shape {x.shape}")
    if a.shape != (n,) or c.shape != (n,):
        raise ValueError(
            f"actions {a.shape} and losses {c.shape} must both be [{n}] like contexts"
        )
    p = np.ones(n) if propensities is None else np.asarray(propensities, np.float64)
    if p.shape != (n,):
        raise ValueError(f"propensities must be [{n}], got {p.shape}")
    if (
        not np.issubdtype(a.dtype, np.integer)
        or a.min(initial=0) < 0
        or (a.max(initial=0) >= num_arms)
    ):
        raise ValueError(f"actions must be integers in [0, {num_arms})")
    if np.any(~(p > 0)) or np.any(p > 1):
        raise ValueError("propensities must lie in (0, 1]")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(c))):
        raise ValueError("contexts and losses must be finite")
    return x, a, c, p


def scaled_prior(prior: Prior | None, strength: jax.Array | float) -> Prior | None:
    """The prior with each arm's statistics scaled to weigh as `strength` attempts.

    xx_a and xc_a are multiplied by strength / weight_a; theta0 and weight are
    kept. strength = inf leaves them bitwise: a Python inf skips the multiply,
    a traced inf multiplies by exactly 1. An arm with weight 0 (no prior rows)
    has zero statistics and is left as it is. A finite strength on a prior
    without `weight` (built by hand as Prior(xx, xc)) has no defined scale: the
    statistics become NaN, so the misuse shows in every score.

    Args:
      prior: warm-start statistics or None (returned as is).
      strength: [] n > 0 (Hyper.strength), inf for "as built".

    Returns:
      Prior of the same structure, float32.
    """
    if prior is None or (isinstance(strength, float) and strength == float("inf")):
        return prior
    strength = jnp.asarray(strength, jnp.float32)
    if prior.weight is None:
        weight = jnp.full(prior.xc.shape[:1], jnp.nan, jnp.float32)
    else:
        weight = jnp.asarray(prior.weight, jnp.float32)
    # an arm without rows has zero statistics: any finite scale keeps them 0
    ratio = strength / jnp.where(weight == 0, jnp.float32(1.0), weight)  # NaN stays
    scale = jnp.where(jnp.isinf(strength), jnp.float32(1.0), ratio)  # [K]
    return prior._replace(
        xx=jnp.asarray(prior.xx, jnp.float32) * scale[:, None, None],
        xc=jnp.asarray(prior.xc, jnp.float32) * scale[:, None],
    )


def unplayed_override(
    count: jax.Array,
    mean: jax.Array,
    width_sq: jax.Array | None,
    prior_mean: jax.Array,
    cold_width_sq: jax.Array | None = None,
) -> tuple[jax.Array, jax.Array | None]:
    """Scores of arms never played under a "published" prior (module docstring).

    Args:
      count: [K] int32 plays per arm.
      mean: [K] theta_a.x of the learner's statistics.
      width_sq: [K] x^T A_a^-1 x, or None (a learner without a width).
      prior_mean: [K] theta0_a.x, the prior's fit.
      cold_width_sq: [] x.x / reg, the width of A^-1 = I / reg (with width_sq).

    Returns:
      (mean [K], width_sq [K] or None) with unplayed arms' entries replaced.
    """
    unplayed = count == 0
    mean = jnp.where(unplayed, prior_mean, mean)
    if width_sq is not None:
        width_sq = jnp.where(unplayed, cold_width_sq, width_sq)
    return mean, width_sq
