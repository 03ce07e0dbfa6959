"""Bias and variance of DM, IPS and DR (policy value and imputed loss vectors) vs n.

Runs `mjx_bite.ope.bias_variance` on a synthetic ground truth (a few foods whose
instances differ in expected loss, which is what biases per-food DM) or, with
--outcomes, on an outcome-table npz (arrays success [N, K, S], valid [N, K, S], food
[N]). Two fixed target policies: "instance" (0.8 on each instance's best action,
the rest uniform) and "food" (the same on each food's best average action, which DM
evaluates without herding bias). Writes ope_bias_variance.{csv,md,png}, config.json
and provenance.json to --out.

  PYTHONPATH=. python scripts/ope_bias_variance.py --out /tmp/ope --num-reps 1000
"""

import argparse
import io
import os
import pathlib

import jax
import numpy as np
import pandas as pd

jax.config.update(
    "jax_compilation_cache_dir", os.path.expanduser("~/.cache/mjx_bite/jax")
)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mjx_bite import io as mio  # noqa: E402
from mjx_bite import ope  # noqa: E402


def synthetic_truth(seed: int, num_foods: int = 4, per_food: int = 250, k: int = 6):
    """Per-instance expected losses: sigmoid(food offset + food slope * latent)."""
    rng = np.random.default_rng(seed)
    offset = rng.normal(0.0, 1.0, size=(num_foods, k))
    slope = rng.normal(0.0, 1.5, size=(num_foods, k))  # within-food variation
    food = np.repeat(np.arange(num_foods), per_food)
    latent = rng.uniform(-1.0, 1.0, size=food.size)  # e.g. size, ripeness, pose
    logits = offset[food] + slope[food] * latent[:, None]
    return 1.0 / (1.0 + np.exp(-logits)), food


def outcome_truth(path: pathlib.Path):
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


def target_policies(mean_loss: np.ndarray, food: np.ndarray, greedy: float = 0.8):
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


def markdown(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    fmt = lambda v: f"{v:.4g}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += [
        "| " + " | ".join(fmt(v) for v in row) + " |"
        for row in df.itertuples(index=False)
    ]
    return "\n".join(lines) + "\n"


def plot(df: pd.DataFrame) -> bytes:
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    for target, style in (("instance", "-"), ("food", ":")):
        for est, color in (("dm", "C0"), ("ips", "C1"), ("dr", "C2")):
            d = df[(df.target == target) & (df.estimator == est)]
            label = f"{est.upper()} ({target} target)"
            if target == "food" and est == "dr":
                label += ", = DM"  # in-sample per-food model: the correction is 0
            axes[0].plot(d.n, d.bias.abs(), style, color=color, marker="o", label=label)
            axes[1].plot(d.n, d.sd, style, color=color, marker="o", label=label)
            if est != "ips" and target == "instance":
                axes[2].plot(
                    d.n,
                    d.vec_bias_rms.where(d.vec_bias_rms > 0),  # 0: within noise
                    "-",
                    color=color,
                    marker="o",
                    label=f"{est.upper()} bias (rms)",
                )
                axes[2].plot(
                    d.n,
                    d.vec_sd,
                    "--",
                    color=color,
                    marker="s",
                    label=f"{est.upper()} sd",
                )
    d = df[(df.target == "instance") & (df.estimator == "dr")]
    axes[0].plot(d.n, 2 * d.bias_se, color="grey", lw=0.8, label="2 x Monte Carlo se")
    mc = d.vec_sd / np.sqrt(d.num_reps)  # below this a per-entry bias is unresolved
    axes[2].plot(d.n, mc, color="grey", lw=0.8, label="DR per-entry Monte Carlo se")
    titles = ("|bias| of policy value", "sd of policy value", "imputed loss vectors")
    for ax, title in zip(axes, titles, strict=True):
        ax.set(xscale="log", yscale="log", xlabel="logged rows n", title=title)
        ax.legend(fontsize=7)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return buf.getvalue()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, required=True)
    parser.add_argument("--sizes", default="100,300,1000,3000,10000")
    parser.add_argument("--num-reps", type=int, default=1000)
    parser.add_argument("--chunk", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--outcomes", type=pathlib.Path, default=None)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    if args.outcomes is None:
        mean_loss, food = synthetic_truth(args.seed)
    else:
        mean_loss, food = outcome_truth(args.outcomes)
    key = jax.random.key(args.seed)
    frames = []
    for name, pi in target_policies(mean_loss, food).items():  # two structural runs
        res = ope.bias_variance(
            key, mean_loss, food, pi, sizes, args.num_reps, args.chunk
        )
        frames.append(pd.DataFrame(res).assign(target=name))
    df = pd.concat(frames, ignore_index=True)
    df = df[["target"] + [c for c in df.columns if c != "target"]]
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(df.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    mio.atomic_write_text(args.out / "ope_bias_variance.csv", df.to_csv(index=False))
    mio.atomic_write_text(args.out / "ope_bias_variance.md", markdown(df))
    mio.atomic_write_bytes(args.out / "ope_bias_variance.png", plot(df))
    mio.write_provenance(args.out, {k: str(v) for k, v in vars(args).items()})
    print(f"wrote {args.out}/ope_bias_variance.{{csv,md,png}}")


if __name__ == "__main__":
    main()
