"""When a learner refreshes and restores: the runner's static block structure.

T rounds run as blocks of `block` rounds; after each block the learner's
`refresh` runs (it empties buffers and re-derives drifting quantities), and
after every k-th block its `restore` runs instead (the discounted learners'
regulariser replenishment, which includes a refresh; bandits/discount.py).
Both schedules are static scans, not a lax.cond: vmap would turn a cond on a
learner's own state into running both branches for every learner, and a
restore costs O(K d'^3) while a refresh costs O(K d'^2 R).

    period = (k - 1) blocks + refresh each, 1 block + restore
    T = periods * k * block + rem blocks (refresh each) + tail rounds (neither)

A call that ends on a restore runs that last one after the scan (a cond on the
scan's counter, which no learner's state decides, skips it inside), so that XLA
drops it when nothing reads the final state, as `run.make_run`'s metrics don't.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp

from mjx_bite.bandits.base import Bandit


def blocks_of(bandit: Bandit, horizon: int, refresh_every: int) -> tuple[int, int]:
    """(block, k): rounds per block and blocks per restore for this learner.

    block = min(refresh_every, the learner's max_refresh_every, restore_every, T),
    k = restore_every // block (restores come every k * block <= restore_every
    rounds); k = 0 for learners without a restore.
    """
    block = min(
        int(refresh_every),
        bandit.max_refresh_every or horizon,
        bandit.restore_every or horizon,
    )
    block = max(1, min(block, horizon))
    k = bandit.restore_every // block if bandit.restore is not None else 0
    return block, k


def scan_rounds(
    one_round: Callable[[Any, Any], tuple[Any, Any]],
    carry: Any,
    xs: Any,
    horizon: int,
    block: int,
    k: int,
    refresh: Callable[[Any], Any],
    restore: Callable[[Any], Any] | None,
) -> tuple[Any, Any]:
    """lax.scan of one_round over T rounds with the refresh/restore schedule.

    Args:
      one_round: (carry, x_t) -> (carry, out_t), as for lax.scan.
      carry: the initial carry.
      xs: pytree of [T, ...] per-round inputs.
      horizon: T (static).
      block, k: from `blocks_of`.
      refresh, restore: carry -> carry (restore unused when k = 0).

    Returns:
      (final carry, pytree of [T, ...] outputs), as lax.scan(one_round, carry, xs).
    """
    num_blocks, tail = divmod(horizon, block)
    periods, rem = divmod(num_blocks, k) if k else (0, num_blocks)

    def cut(lo: int, hi: int, *shape: int) -> Any:
        return jax.tree.map(lambda v: v[lo:hi].reshape(*shape, *v.shape[1:]), xs)

    def refreshed_blocks(c: Any, xb: Any) -> tuple[Any, Any]:  # xb [n, block, ...]
        def body(c, x):
            c, out = jax.lax.scan(one_round, c, x)
            return refresh(c), out

        c, out = jax.lax.scan(body, c, xb)
        return c, _merge_leading(out)

    # When the call ends on a restore, the last one runs after the scan, where
    # XLA drops it if nothing reads the final carry (make_run returns metrics
    # only); inside the scan it is skipped by a cond on the scan's own counter,
    # the same for every learner, so vmap keeps it a cond (one branch runs).
    ends_on_restore = periods > 0 and not rem and not tail

    def period(c: Any, xp: Any) -> tuple[Any, Any]:  # xp ([k, block, ...], [])
        xp, index = xp
        outs = []
        if k > 1:
            c, out = refreshed_blocks(c, jax.tree.map(lambda v: v[: k - 1], xp))
            outs.append(out)
        c, out = jax.lax.scan(one_round, c, jax.tree.map(lambda v: v[k - 1], xp))
        outs.append(out)
        if ends_on_restore:
            c = jax.lax.cond(index < periods - 1, restore, lambda c: c, c)
        else:
            c = restore(c)
        return c, _concat(outs)

    outs, start = [], 0
    if periods:
        span = periods * k * block
        xp = (cut(0, span, periods, k, block), jnp.arange(periods, dtype=jnp.int32))
        carry, out = jax.lax.scan(period, carry, xp)
        outs.append(_merge_leading(out))
        start = span
        if ends_on_restore:
            carry = restore(carry)
    if rem:
        span = rem * block
        carry, out = refreshed_blocks(carry, cut(start, start + span, rem, block))
        outs.append(out)
        start += span
    if tail:
        carry, out = jax.lax.scan(
            one_round, carry, jax.tree.map(lambda v: v[start:], xs)
        )
        outs.append(out)
    return carry, _concat(outs)


def _merge_leading(out: Any) -> Any:
    """[n, m, ...] -> [n * m, ...] on every leaf."""
    return jax.tree.map(lambda v: v.reshape(v.shape[0] * v.shape[1], *v.shape[2:]), out)


def _concat(outs: list[Any]) -> Any:
    """Concatenates a list of output pytrees along the round axis."""
    if len(outs) == 1:
        return outs[0]
    return jax.tree.map(lambda *vs: jnp.concatenate(vs), *outs)
