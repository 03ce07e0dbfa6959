"""Device memory: a learner's state, compiled programs' peaks, chunks that fit.

XLA's buffer assignment knows what a program needs before it runs:
`jax.jit(f).lower(...).compile().memory_analysis()` reports the bytes of its
arguments, outputs and temporaries (on CPU too, and from shapes alone when
`lower` is given `jax.ShapeDtypeStruct`s), so a batch size can be chosen from
the program that will run instead of from a model of it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import jax

from mjx_bite.bandits.base import Bandit


def compiled_peak_bytes(compiled: Any) -> int:
    """Bytes one device holds while a compiled program runs.

    Arguments + outputs + temporaries, less the outputs that reuse a donated
    argument's buffer (counted once). For a program sharded over several devices
    the sizes are those of one device.

    Args:
      compiled: a `jax.stages.Compiled` (from `jax.jit(f).lower(...).compile()`).

    Returns:
      Peak bytes, or raises ValueError when the backend reports no analysis.
    """
    stats = compiled.memory_analysis()
    if stats is None:
        raise ValueError("this backend reports no memory analysis of its programs")
    return int(
        stats.argument_size_in_bytes
        + stats.output_size_in_bytes
        + stats.temp_size_in_bytes
        - stats.alias_size_in_bytes
    )


def largest_fitting_batch(
    guess: int,
    cap: int,
    step: int,
    budget: int,
    peak_bytes: Callable[[int], int],
) -> int:
    """The largest multiple of `step` in [step, cap] whose program fits `budget`.

    A batched program's peak is close to affine in its batch size (per-item
    buffers plus shared ones), so two measurements give the size that fits; that
    size is then measured itself and stepped down until it fits, so the answer
    always rests on a measured peak. Every call of `peak_bytes` compiles a program,
    so it is called two to four times, and once when `guess` is `cap` and fits
    (twice when `cap` fits within the first size's peak in proportion).

    Args:
      guess: a first size (a multiple of `step`), e.g. from a model of the state.
      cap: the largest size wanted (a multiple of `step`).
      step: sizes are multiples of it (the device count).
      budget: bytes per device.
      peak_bytes: size -> bytes per device of the compiled program at that size.

    Returns:
      The batch size.

    Raises:
      ValueError: even `step` items (one per device) need more than `budget`.
    """
    measured: dict[int, int] = {}

    def peak(size: int) -> int:
        if size not in measured:
            measured[size] = int(peak_bytes(size))
        return measured[size]

    def clip(size: float) -> int:
        return max(step, min(cap, int(size) // step * step))

    size = clip(guess)
    if peak(size) <= budget and size == cap:
        return size
    # A second point. Over the budget: half the size. Within it: the size its
    # peak allows in proportion, which fits too where the peak is affine with a
    # non-negative shared part (it grows no faster than in proportion), so that
    # a cap within that bound is measured second and taken: two compiles, the
    # second one the program that runs.
    if peak(size) <= budget:
        other = clip(size * budget / max(peak(size), 1))
    else:
        other = clip(size // 2)
    if other == size:
        other = clip(size + step) if size < cap else clip(size - step)
    if other != size:
        (lo, p_lo), (hi, p_hi) = sorted(((size, peak(size)), (other, peak(other))))
        slope = max(1.0, (p_hi - p_lo) / (hi - lo))  # bytes per item
        size = clip(lo + (budget - p_lo) / slope)
    while peak(size) > budget and size > step:
        # step down by the excess (the slope's estimate), at least one step
        slope = max(1.0, peak(size) / size)
        size = clip(min(size - step, size - (peak(size) - budget) / slope))
    if peak(size) > budget:
        raise ValueError(
            f"a batch of {step} (one per device) needs {peak(size):,} bytes per "
            f"device at its compiled peak, more than the budget of {budget:,}"
        )
    fitting = [s for s, p in measured.items() if p <= budget]
    return max(fitting)


def state_bytes(bandit: Bandit, refactor: bool = False) -> int:
    """Bytes of one learner's state (float32): K (d'^2 (1 + refactor) + 2 d').

    A pooled learner (bandits/pooled.py) holds K (m^2 + 2 m) for its m pool rows;
    LinUCB's deferred form adds its buffer of M corrections, M (d' + 2). dlinucb
    holds one more [d', d'] matrix per arm (M = V^-1 V~ V^-1) and one more [d']
    vector (theta), plus R (2 d' + 3) for its deferred form's buffer; degreedy
    one more matrix (W) and vector (theta).
    """
    if bandit.takes_index:
        rows = int(dict(bandit.options)["pool_size"])
        return 4 * bandit.num_arms * (rows * rows + 2 * rows)
    width = bandit.dim + 1
    options = dict(bandit.options)
    # the discounted learners store M (dlinucb) or W (degreedy), and theta
    extra = int(bandit.name in ("dlinucb", "degreedy"))
    matrices = 1 + int(refactor) + extra
    total = 4 * bandit.num_arms * (width * width * matrices + (2 + extra) * width)
    if bandit.name == "dlinucb":
        if options.get("update_form") == "deferred":
            total += 4 * options["restore_every"] * (2 * width + 3)  # step buffer
        return total
    slots = int(options.get("deferred_slots", 0))
    return total + 4 * slots * (width + 2)


# On a CPU, chunks beyond a few hundred learners leave the caches and have been
# seen to stall XLA's thread pool; accelerators take whatever memory allows.
CPU_MAX_CHUNK = 256


def default_memory_budget(device: jax.Device) -> int:
    """Bytes one chunk may use: half the accelerator's memory, or 2 GiB on CPU."""
    try:
        stats = device.memory_stats() or {}
    except Exception:  # noqa: BLE001 - not every backend reports memory
        stats = {}
    if "bytes_limit" in stats:
        return int(stats["bytes_limit"] * 0.5)
    return 2 * 1024**3


def auto_chunk_size(
    bandit: Bandit,
    horizon: int,
    num_learners: int,
    num_devices: int,
    budget: int,
    refactor: bool = False,
    max_chunk: int | None = None,
    peak_bytes: Callable[[int], int] | None = None,
) -> int:
    """Learners per chunk that fit `budget` bytes, a multiple of the device count.

    `max_chunk` caps the learners per device (CPU_MAX_CHUNK on a CPU).

    With `peak_bytes` (chunk size -> bytes per device at the compiled program's
    peak, `compiled_peak_bytes`), the chunk is the largest whose compiled
    program fits the budget (`largest_fitting_batch`), starting from the
    model below. Without it, the model alone: each learner needs its state about
    three times (carry, init temporaries without a shared start) plus its
    per-round traces (4 arrays of T words).
    """
    per_learner = 3 * state_bytes(bandit, refactor) + 16 * horizon
    cap = _round_up(num_learners, num_devices)
    if max_chunk:
        cap = min(cap, max_chunk * num_devices)
    fit = max(1, budget // per_learner) * num_devices
    chunk = min(fit, cap)
    chunk = max(num_devices, chunk - chunk % num_devices)
    if peak_bytes is None:
        return chunk
    return largest_fitting_batch(chunk, cap, num_devices, budget, peak_bytes)


def _round_up(n: int, m: int) -> int:
    return -(-n // m) * m
