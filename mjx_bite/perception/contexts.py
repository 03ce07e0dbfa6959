"""Context tables: features of every instance, their variants, files and metrics.

Normalisation (this fixes what LinUCB's ``alpha`` and ``reg`` mean): every
feature set is multiplied by one scalar per width so that the mean Euclidean
norm over the TRAINING instances (seen foods, split "train") is 1, i.e.
``||x|| ~ 1`` on average; the constant 1 a learner prepends is therefore on the
same scale. SPANet features are ReLU outputs (>= 0) and are not centred. The
PCA variant centres on the training mean, projects onto the top-d eigenvectors
of the training covariance of the wide network's features and is then scaled
the same way; the random-projection variant multiplies the wide network's raw
features by a fixed Gaussian matrix (keyed) and is scaled the same way.
"""

from __future__ import annotations

import pathlib
from typing import NamedTuple

import jax
import numpy as np

from mjx_bite.io import atomic_save_npz, load_npz
from mjx_bite.linear_fit import ridge_predict
from mjx_bite.perception.table import BACKGROUNDS, NUM_ACTIONS


class ContextTable(NamedTuple):
    """Contexts of N instances (the schema of DIR/contexts_d{d}.npz)."""

    features: np.ndarray  # [N, d] float32, normalised (module docstring)
    food: np.ndarray  # [N] unicode food name
    background: np.ndarray  # [N] unicode background name
    instance: np.ndarray  # [N] int64 row of the OutcomeTable
    seen: np.ndarray  # [N] bool, food used in training
    split: np.ndarray  # [N] unicode "train" / "test"
    pred_success: np.ndarray  # [N, 6] float32 network-predicted success rates
    views: np.ndarray  # [N, V, d] float32 every rendered view; views[:, 0] is features


def norm_scale(features: np.ndarray, train: np.ndarray) -> float:
    """Scalar making the mean norm of the training rows 1 (1.0 if all zero)."""
    mean_norm = float(np.mean(np.linalg.norm(features[train], axis=1)))
    return 1.0 / mean_norm if mean_norm > 0 else 1.0


def normalise(features: np.ndarray, train: np.ndarray) -> np.ndarray:
    """Features [N, d] scaled so that training rows have mean norm 1 (float32)."""
    return (features * norm_scale(features, train)).astype(np.float32)


def normalise_views(
    features: np.ndarray, extra: np.ndarray | None, train: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``normalise`` of view 0, with the same scale applied to the other views.

    Args:
      features: [N, d] raw features of view 0 (the scale comes from its
        training rows, so a table with one view is unchanged).
      extra: [N, V-1, d] raw features of the other views, or None.
      train: [N] bool training rows.

    Returns:
      (features [N, d], views [N, V, d]) float32, views[:, 0] == features.
    """
    scale = norm_scale(features, train)
    first = (features * scale).astype(np.float32)
    if extra is None or extra.shape[1] == 0:
        return first, first[:, None]
    rest = (extra * scale).astype(np.float32)
    return first, np.concatenate([first[:, None], rest], axis=1)


def pca_features(
    wide: np.ndarray,
    train: np.ndarray,
    dims: tuple[int, ...],
    extra: np.ndarray | None = None,
) -> dict:
    """PCA variants of wide features [N, D]: {d: (features [N, d], views)}.

    Components are eigenvectors of the training covariance of view 0 (``eigh``
    of D x D, so d may exceed the number of training rows: the extra directions
    carry no training variance but do vary on other instances); the other views
    ``extra`` [N, V-1, D] go through the same centring and projection.
    """
    wide = np.asarray(wide, np.float64)
    mean = wide[train].mean(0)
    centred = wide - mean
    cov = centred[train].T @ centred[train] / max(int(train.sum()) - 1, 1)
    _, vecs = np.linalg.eigh(cov)
    vecs = vecs[:, ::-1]  # descending variance
    rest = None if extra is None else np.asarray(extra, np.float64) - mean
    out = {}
    for d in dims:
        if d > wide.shape[1]:
            raise ValueError(
                f"PCA width {d} exceeds the wide features' {wide.shape[1]}"
            )
        out[d] = normalise_views(
            centred @ vecs[:, :d], None if rest is None else rest @ vecs[:, :d], train
        )
    return out


def randproj_features(
    key: jax.Array,
    wide: np.ndarray,
    train: np.ndarray,
    dims: tuple[int, ...],
    extra: np.ndarray | None = None,
) -> dict:
    """Fixed Gaussian random projections of wide features: {d: (features, views)}.

    The other views ``extra`` [N, V-1, D] go through the same projection.
    """
    out = {}
    rest = None if extra is None else np.asarray(extra, np.float64)
    for d in dims:
        proj = np.asarray(
            jax.random.normal(jax.random.fold_in(key, d), (wide.shape[1], d)),
            np.float64,
        )
        out[d] = normalise_views(
            np.asarray(wide, np.float64) @ proj,
            None if rest is None else rest @ proj,
            train,
        )
    return out


def make_table(features, table, rates_pred, seen, split, views=None) -> ContextTable:
    """Assembles a ContextTable from features [N, d] and an OutcomeTable.

    ``views`` [N, V, d] holds every rendered view (default: features alone).
    """
    names = np.asarray(table.food_names)
    features = np.asarray(features, np.float32)
    views = features[:, None] if views is None else np.asarray(views, np.float32)
    if views.shape[0] != features.shape[0] or views.shape[2] != features.shape[1]:
        raise ValueError(
            f"views must be [N, V, d] with features [N, d]; got {views.shape} "
            f"and {features.shape}"
        )
    return ContextTable(
        features=features,
        food=names[np.asarray(table.food)].astype(str),
        background=np.asarray(BACKGROUNDS)[np.asarray(table.background)].astype(str),
        instance=np.arange(len(table.food), dtype=np.int64),
        seen=np.asarray(seen, bool),
        split=np.asarray(split).astype(str),
        pred_success=np.asarray(rates_pred, np.float32),
        views=views,
    )


def save_contexts(path: str | pathlib.Path, ctx: ContextTable) -> pathlib.Path:
    """Writes a ContextTable atomically as npz (unicode arrays, no pickles)."""
    return atomic_save_npz(path, **ctx._asdict())


def load_contexts(path: str | pathlib.Path) -> ContextTable:
    """Loads a ContextTable written by ``save_contexts``."""
    arrays = load_npz(path)
    missing = [f for f in ContextTable._fields if f not in arrays]
    if missing:
        raise ValueError(f"{path}: missing arrays {missing}")
    return ContextTable(**{f: arrays[f] for f in ContextTable._fields})


def _nan_mae(pred: np.ndarray, true: np.ndarray) -> float:
    err = np.abs(pred - true)
    return float(np.nanmean(err)) if np.isfinite(err).any() else float("nan")


def heldout_mae(ctx: ContextTable, rates: np.ndarray) -> tuple[float, float]:
    """Success MAE on held-out seen instances: (network, per-food training mean).

    Args:
      ctx: contexts with predictions.
      rates: [N, 6] success rates of the OutcomeTable (NaN: no valid seed).
    """
    train = ctx.split == "train"
    test = (ctx.split == "test") & ctx.seen
    food_mean = np.zeros_like(rates)
    for f in np.unique(ctx.food[test]):
        rows = train & (ctx.food == f)
        food_mean[ctx.food == f] = np.nanmean(rates[rows], axis=0)
    return _nan_mae(ctx.pred_success[test], rates[test]), _nan_mae(
        food_mean[test], rates[test]
    )


def heldout_linear_mae(
    ctx: ContextTable, rates: np.ndarray, reg: float = 1e-3
) -> float:
    """Success MAE on held-out seen instances of a ridge fit on the features.

    The fit (linear_fit.ridge_predict, the sweeps' best-linear-policy fit) maps
    [1, x] to the six success rates on the training instances of seen foods;
    predictions are clipped to [0, 1]. It measures what a linear learner can
    read from the features, whatever made them (network, PCA, projection).

    Args:
      ctx: contexts (features normalised as in the module docstring).
      rates: [N, 6] success rates of the OutcomeTable (NaN: no valid seed).
      reg: ridge regulariser relative to the number of fitted rows.
    """
    fit = np.flatnonzero(
        (ctx.split == "train") & ctx.seen & np.isfinite(rates).all(axis=1)
    )
    test = (ctx.split == "test") & ctx.seen
    if fit.size == 0 or not test.any():
        return float("nan")
    pred = np.clip(ridge_predict(ctx.features, rates, fit, reg), 0.0, 1.0)
    return _nan_mae(pred[test], rates[test])


def probe_accuracy(ctx: ContextTable) -> float:
    """Nearest-centroid food classification of held-out seen instances.

    Centroids are the mean training features of each seen food (Euclidean, on
    the normalised features).
    """
    train = ctx.split == "train"
    test = (ctx.split == "test") & ctx.seen
    foods = np.unique(ctx.food[train])
    if not test.any() or foods.size == 0:
        return float("nan")
    cent = np.stack([ctx.features[train & (ctx.food == f)].mean(0) for f in foods])
    x = ctx.features[test].astype(np.float64)
    dist = (x * x).sum(1)[:, None] - 2.0 * x @ cent.T + (cent * cent).sum(1)[None]
    return float(np.mean(foods[np.argmin(dist, 1)] == ctx.food[test]))


def baseline_rows(ctx: ContextTable, rates: np.ndarray, dim: int) -> list[dict]:
    """SPANet-baseline and oracle expected success per food, pooled over backgrounds.

    expected_success: mean over the food's instances of the success rate of
    argmax of the network's prediction; oracle_success: mean of each instance's
    best action's rate (the bandit oracle's per-round best arm).
    """
    if rates.shape[1] != NUM_ACTIONS:
        raise ValueError(f"rates must be [N, {NUM_ACTIONS}], got {rates.shape}")
    chosen = np.argmax(ctx.pred_success, axis=1)
    got = rates[np.arange(len(chosen)), chosen]
    best = np.nanmax(np.where(np.isnan(rates), -np.inf, rates), axis=1)
    rows = []
    for f in dict.fromkeys(ctx.food.tolist()):  # first-seen order
        m = ctx.food == f
        rows.append(
            dict(
                food=f,
                dim=dim,
                expected_success=float(np.nanmean(got[m])),
                oracle_success=float(np.mean(best[m])),
            )
        )
    return rows
