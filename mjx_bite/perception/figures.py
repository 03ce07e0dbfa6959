"""PNG figures of the featurize stage: training curves and example crops."""

from __future__ import annotations

import io
import pathlib

import numpy as np

from mjx_bite.io import atomic_write_bytes


def _save(fig, path: pathlib.Path) -> pathlib.Path:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def training_curves(path, curves: dict, food_mean_mae: float) -> pathlib.Path:
    """Training loss and held-out success MAE per epoch, one line per width d.

    Args:
      path: PNG file to write.
      curves: d -> (train_loss [E], heldout_mae [E]).
      food_mean_mae: MAE of predicting each food's training mean (reference).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_loss, ax_mae) = plt.subplots(1, 2, figsize=(10, 4))
    for d, (loss, mae) in sorted(curves.items()):
        ax_loss.plot(np.arange(1, len(loss) + 1), loss, label=f"d={d}")
        if len(mae):
            ax_mae.plot(np.arange(1, len(mae) + 1), mae, label=f"d={d}")
    ax_mae.axhline(food_mean_mae, color="k", ls="--", label="per-food mean")
    ax_loss.set(xlabel="epoch", ylabel="training loss", title="training loss")
    ax_mae.set(
        xlabel="epoch",
        ylabel="success MAE",
        title="held-out seen instances: success MAE",
    )
    ax_mae.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def example_crops(path, rgbd, food, seen, per_food: int = 2) -> pathlib.Path:
    """A grid of RGB crops, ``per_food`` per food, seen and unseen foods labelled.

    Args:
      path: PNG file to write.
      rgbd: [N, R, R, 4] crops.
      food: [N] food names.
      seen: [N] bool.
      per_food: crops shown per food.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(dict.fromkeys(np.asarray(food).tolist()))
    cols = 6
    cells = []
    for n in names:  # spread over each food's instances (hence backgrounds)
        idx = np.nonzero(np.asarray(food) == n)[0]
        pick = np.unique(np.linspace(0, idx.size - 1, per_food).round().astype(int))
        cells += [(n, i) for i in idx[pick]]
    rows = max(1, -(-len(cells) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(cols * 1.6, rows * 1.8))
    axes = np.atleast_1d(axes).reshape(-1)
    for ax in axes:
        ax.axis("off")
    for ax, (name, i) in zip(axes, cells):
        ax.imshow(np.clip(rgbd[i, ..., :3], 0, 1), origin="lower")
        ax.set_title(f"{name}\n({'seen' if seen[i] else 'UNSEEN'})", fontsize=7)
    fig.tight_layout()
    return _save(fig, path)
