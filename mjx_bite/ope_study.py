"""Bias and variance of DM, IPS and DR against a simulator's ground truth.

Ground truth is each instance's expected loss per action (from an outcome table,
or a synthetic one whose instances differ within a food, which is what biases
per-food DM). Two fixed target policies: "instance" (0.8 on each instance's best
action, the rest uniform) and "food" (the same on each food's best average
action, which DM evaluates without herding bias).
"""

from __future__ import annotations

import os
import pathlib

import jax
import numpy as np
import pandas as pd

from mjx_bite import io as mio
from mjx_bite import ope


def synthetic_truth(
    seed: int, num_foods: int = 4, per_food: int = 250, k: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """Per-instance expected losses: sigmoid(food offset + food slope * latent)."""
    rng = np.random.default_rng(seed)
    offset = rng.normal(0.0, 1.0, size=(num_foods, k))
    slope = rng.normal(0.0, 1.5, size=(num_foods, k))  # within-food variation
    food = np.repeat(np.arange(num_foods), per_food)
    latent = rng.uniform(-1.0, 1.0, size=food.size)  # e.g. size, ripeness, pose
    logits = offset[food] + slope[food] * latent[:, None]
    return 1.0 / (1.0 + np.exp(-logits)), food


def outcome_truth(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Mean loss [N, K] = 1 - success rate over valid seeds, from an outcome npz."""
    arrays = mio.load_npz(path)
    missing = {"success", "valid", "food"} - set(arrays)
    if missing:
        raise ValueError(f"{path}: missing arrays {sorted(missing)}")
    valid = arrays["valid"].astype(bool)
    count = valid.sum(-1)
    keep = (count > 0).all(1)
    if not keep.any():
        raise ValueError(f"{path}: no instance has a valid rollout for every action")
    print(f"{(~keep).sum()} instances dropped (an action with no valid rollout)")
    rate = (arrays["success"].astype(bool) & valid).sum(-1) / np.maximum(count, 1)
    return (1.0 - rate)[keep], arrays["food"][keep]


def target_policies(
    mean_loss: np.ndarray, food: np.ndarray, greedy: float = 0.8
) -> dict[str, np.ndarray]:
    """The two fixed target policies, [N, K] action probabilities each."""
    n, k = mean_loss.shape
    _, food_id = np.unique(food, return_inverse=True)
    food_mean = np.stack(
        [mean_loss[food_id == f].mean(0) for f in range(food_id.max() + 1)]
    )
    out = {}
    for name, best in (
        ("instance", mean_loss.argmin(1)),
        ("food", food_mean.argmin(1)[food_id]),
    ):
        pi = np.full((n, k), (1.0 - greedy) / k)
        pi[np.arange(n), best] += greedy
        out[name] = pi
    return out


def run_study(
    mean_loss: np.ndarray,
    food: np.ndarray,
    sizes: list[int],
    num_reps: int,
    seed: int,
    out_dir: str | os.PathLike | None = None,
    chunk: int = 50,
) -> pd.DataFrame:
    """Runs ope.bias_variance for both targets; writes csv, md and png if asked.

    Args:
      mean_loss: [N, K] true expected losses.
      food: [N] food label of each instance.
      sizes: logged-data sizes n.
      num_reps: repetitions per n (vmapped).
      seed: PRNG seed.
      out_dir: where to write ope_bias_variance.{csv,md,png}, or None.
      chunk: repetitions per vmapped call.

    Returns:
      One row per (target, n, estimator).
    """
    from mjx_bite.analysis.plots import plot_ope_study
    from mjx_bite.analysis.tables import to_markdown

    key = jax.random.key(seed)
    frames = []
    for name, pi in target_policies(mean_loss, food).items():  # two structural runs
        res = ope.bias_variance(key, mean_loss, food, pi, sizes, num_reps, chunk)
        frames.append(pd.DataFrame(res).assign(target=name))
    df = pd.concat(frames, ignore_index=True)
    df = df[["target"] + [c for c in df.columns if c != "target"]]
    if out_dir is not None:
        out = pathlib.Path(out_dir)
        mio.atomic_write_text(out / "ope_bias_variance.csv", df.to_csv(index=False))
        mio.atomic_write_text(out / "ope_bias_variance.md", to_markdown(df))
        mio.atomic_write_bytes(out / "ope_bias_variance.png", plot_ope_study(df))
    return df
