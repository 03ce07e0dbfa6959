"""Figures: regret curves, the protocol's action counts and its frontier."""

from __future__ import annotations

import io
import os
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from mjx_bite.constants import ACTION_NAMES  # noqa: E402
from mjx_bite.io import atomic_write_bytes  # noqa: E402


def plot_regret_curves(
    path: str | os.PathLike,
    checkpoints: np.ndarray,
    means: np.ndarray,
    cis: np.ndarray,
    labels: list[str],
    title: str = "",
) -> None:
    """Cumulative regret vs rounds: mean with a 95% CI band per curve.

    Args:
      path: PNG to write (atomically).
      checkpoints: [C] round counts.
      means: [R, C] mean cumulative regret.
      cis: [R, C] CI half-widths.
      labels: R legend entries.
      title: figure title.
    """
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for mean, ci, label in zip(means, cis, labels, strict=True):
        style = "--" if label.startswith(("uniform", "oracle")) else "-"
        (line,) = ax.plot(checkpoints, mean, style, label=label, lw=1.6)
        ax.fill_between(
            checkpoints, mean - ci, mean + ci, color=line.get_color(), alpha=0.2, lw=0
        )
    ax.set_xlabel("round")
    ax.set_ylabel("cumulative pseudo-regret")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def plot_ope_study(df: pd.DataFrame) -> bytes:
    """PNG bytes: |bias| and sd of the policy value, and the imputed vectors' bias."""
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


def plot_action_counts(
    path: str | os.PathLike,
    actions: np.ndarray,
    labels: Sequence[str],
    phases: Sequence[tuple[str, int]],
    num_arms: int = 6,
) -> None:
    """Cumulative action counts per attempt, median and 10-90% band over seeds.

    One panel per learner; colour = pitch (VS, TV, TA), line style = roll (0, 90).

    Args:
      path: PNG to write (atomically).
      actions: [G, S, T] int recorded actions.
      labels: G panel titles.
      phases: the schedule, drawn as vertical lines.
      num_arms: K.
    """
    actions = np.asarray(actions)
    num_panels, _, horizon = actions.shape
    attempts = np.arange(1, horizon + 1)
    colours = ("tab:blue", "tab:orange", "tab:green")
    fig, axes = plt.subplots(
        1, num_panels, figsize=(4.2 * num_panels, 3.6), dpi=120, squeeze=False,
        sharey=True,
    )  # fmt: skip
    for ax, acts, label in zip(axes[0], actions, labels, strict=True):
        for a in range(num_arms):
            cum = np.cumsum(acts == a, axis=1)  # [S, T]
            lo, med, hi = np.percentile(cum, [10, 50, 90], axis=0)
            colour = colours[(a // 2) % len(colours)]
            name = ACTION_NAMES[a] if a < len(ACTION_NAMES) else f"a{a}"
            ax.plot(attempts, med, "-" if a % 2 == 0 else "--", color=colour,
                    label=name, lw=1.5)  # fmt: skip
            ax.fill_between(attempts, lo, hi, color=colour, alpha=0.12, lw=0)
        for end in np.cumsum([n for _, n in phases])[:-1]:
            ax.axvline(end + 0.5, color="0.5", lw=0.8, ls=":")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("attempt")
    axes[0, 0].set_ylabel("cumulative count (median, 10-90%)")
    axes[0, -1].legend(fontsize=7, loc="upper left")
    fig.suptitle(" | ".join(f"{f} x{n}" for f, n in phases), fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def plot_frontier(path: str | os.PathLike, rows: pd.DataFrame, targets: dict) -> None:
    """The protocol frontier: carrot optimal rate against TA adoption, 95% CIs.

    One point per setting (colour: prior form; marker: algorithm), the region
    that meets the robot's figures shaded, and the settings no other setting
    beats on both axes joined by a line.

    Args:
      path: PNG to write (atomically).
      rows: protocol_frontier.csv's rows.
      targets: frontier.TARGETS (seeds_ta_last5_ge80, carrot_optimal).
    """
    fig, ax = plt.subplots(figsize=(7, 5), dpi=120)
    x_min, y_min = targets["seeds_ta_last5_ge80"], targets["carrot_optimal"]
    ax.fill_between([x_min, 1.02], y_min, 1.02, color="tab:green", alpha=0.08, lw=0)
    colours = dict(published="tab:red", weighted="tab:blue", none="tab:gray")
    markers = dict(linucb="o", egreedy="s", dlinucb="^", degreedy="v", lints="D")
    for (form, algo), group in rows.groupby(["form", "algorithm"], sort=False):
        ax.errorbar(
            group.seeds_ta_last5_ge80,
            group.carrot_optimal_rate,
            xerr=group.ta_last5_ci95,
            yerr=group.carrot_ci95,
            fmt=markers.get(algo, "o"),
            color=colours.get(form, "k"),
            ms=4,
            lw=0.8,
            alpha=0.8,
            label=f"{form} / {algo}",
        )
    pts = rows[["seeds_ta_last5_ge80", "carrot_optimal_rate"]].to_numpy(float)
    front = [
        p for p in pts if not np.any(np.all(pts >= p, axis=1) & np.any(pts > p, axis=1))
    ]
    front = np.unique(np.asarray(front).reshape(-1, 2), axis=0)
    ax.plot(front[:, 0], front[:, 1], "k-", lw=0.8, alpha=0.6)
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("share of seeds with TA in >= 4 of the last 5 ripe attempts")
    ax.set_ylabel("carrot: rate of the best action")
    ax.set_title("robot protocol: prior form x strength x learner (95% CIs)")
    ax.legend(fontsize=6, loc="lower left", ncol=2)
    save_figure(fig, path)


def save_figure(fig, path: str | os.PathLike) -> None:
    """Writes a figure as PNG atomically (tight layout) and closes it."""
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
