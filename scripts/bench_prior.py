"""prior_from_data's per-arm sums: the einsum ("weighted") against the batched product.

For each (n, d) case: seconds of the float64 einsum (the "weighted" form's) and
of `prior._arm_sums` (one batched BLAS product, the "published" form's), and how
many float32 entries of (xx, xc) differ between the two after the rounding to
float32.

    PYTHONPATH=. python scripts/bench_prior.py --out results/bench_prior
"""

from __future__ import annotations

import argparse
import pathlib
import time

import numpy as np

from mjx_bite.bandits.prior import _arm_sums
from mjx_bite.io import atomic_write_text

K = 6
CASES = ((40, 3), (300, 24), (600, 128), (480, 512), (480, 2048))


def _einsum(x, w, c):
    xx = np.einsum("nk,ni,nj->kij", w, x, x)
    return xx, np.einsum("nk,n,ni->ki", w, c, x)


def _seconds(fn, *args):
    start = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - start, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=None)
    args = parser.parse_args()
    lines = [
        "| n | d' | einsum s | batched s | speed-up | float32 entries differing |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for n, d in CASES:
        rng = np.random.default_rng(d)
        x = rng.normal(size=(n, d)).astype(np.float32).astype(np.float64)
        x = np.concatenate([np.ones((n, 1)), x], axis=1)
        w = np.eye(K)[rng.integers(0, K, n)] / rng.uniform(0.25, 1.0, n)[:, None]
        c = rng.integers(0, 2, n).astype(np.float64)
        t_ein, ref = _seconds(_einsum, x, w, c)
        t_mm, got = _seconds(_arm_sums, x, w, c[:, None])
        differ = sum(
            int((a.astype(np.float32) != b.astype(np.float32)).sum())
            for a, b in zip(got, ref, strict=True)
        )
        total = ref[0].size + ref[1].size
        lines.append(
            f"| {n} | {d + 1} | {t_ein:.3f} | {t_mm:.3f} | {t_ein / t_mm:.1f}x "
            f"| {differ} of {total} |"
        )
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out / "bench_prior.md", text)
    print(text)


if __name__ == "__main__":
    main()
