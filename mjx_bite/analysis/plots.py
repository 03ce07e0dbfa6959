"""Regret-curve figures (matplotlib only)."""

from __future__ import annotations

import io
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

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
