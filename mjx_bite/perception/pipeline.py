"""OutcomeTable -> crops -> trained featurizers -> context tables, with caches.

Three cache layers under ``<cache>/perception/`` (keys via
``mjx_bite.io.content_hash``, which includes the package version):
  renders_<h>.npz       h: render settings, seed, instance geometry, appearance;
  spanet_d<d>_<h>.eqx   h: renders' key, targets, split, training settings, d;
  contexts_<h>/         h: renders' key, every network's weights, the spec.
Deleting any of them only costs time.
"""

from __future__ import annotations

import hashlib
import io
import pathlib
from collections.abc import Callable
from typing import NamedTuple

import equinox as eqx
import jax
import numpy as np

from mjx_bite.io import (
    atomic_save_npz,
    atomic_write_bytes,
    content_hash,
    load_npz,
    verified,
    write_checksum,
)
from mjx_bite.perception import appearance, contexts, render, spanet, train
from mjx_bite.perception.table import OutcomeTable, success_rate

ProgressFactory = Callable[[str, int], Callable[[int], None]]


class FeaturizerSpec(NamedTuple):
    """Typed featurizer settings (the featurize command builds it from config)."""

    dims: tuple[int, ...] = (32, 64, 128, 256, 512, 1024, 2048)
    unseen: tuple[str, ...] = ("banana", "banana_unripe", "banana_ripe")
    test_fraction: float = 0.25
    seed: int = 0
    render: render.RenderParams = render.RenderParams()
    train: train.TrainConfig = train.TrainConfig()
    render_chunk: int = 256
    alternatives: bool = True  # PCA and random projection of the widest network
    views: int = 1  # rendered views per instance (view 0 trains the networks)


class Featurized(NamedTuple):
    """Everything the featurize command writes or reports."""

    contexts: dict  # d -> ContextTable (one trained network per d)
    pca: dict  # d -> ContextTable (PCA of the widest network's features)
    randproj: dict  # d -> ContextTable (random projection of the same)
    curves: dict  # d -> (train_loss [E], heldout_mae [E])
    rgbd: np.ndarray  # [N, R, R, 4] crops
    split: np.ndarray  # [N] "train" / "test"
    hits: dict  # cache layer name -> bool (hit)
    key: str  # contexts cache key


def validate(spec: FeaturizerSpec, table: OutcomeTable) -> np.ndarray:
    """Checks the spec against the table before expensive work; returns seen [N]."""
    if not spec.dims or any(int(d) < 1 for d in spec.dims):
        raise ValueError(f"dims must be positive widths, got {spec.dims}")
    unknown = [f for f in spec.unseen if f not in table.food_names]
    if unknown:
        raise ValueError(
            f"unseen foods {unknown} not in the table's {table.food_names}"
        )
    appearance.appearance_table(tuple(table.food_names))  # raises on unknown foods
    seen_food = np.array([f not in spec.unseen for f in table.food_names])
    seen = seen_food[np.asarray(table.food)]
    if not seen.any():
        raise ValueError("every food is unseen: nothing to train on")
    if spec.render_chunk < 1:
        raise ValueError(f"render_chunk must be >= 1, got {spec.render_chunk}")
    if not (isinstance(spec.views, int) and spec.views >= 1):
        raise ValueError(f"views must be an integer >= 1, got {spec.views!r}")
    train.check_config(spec.train)
    return seen


def _instances(table: OutcomeTable) -> render.Instances:
    return render.Instances(
        np.asarray(table.food, np.int32),
        np.asarray(table.background, np.int32),
        np.asarray(table.shape, np.int32),
        np.asarray(table.half_size, np.float32),
        np.asarray(table.yaw, np.float32),
        np.asarray(table.xy, np.float32),
    )


def _noop(_: int) -> None:
    return None


def _render_view(spec, table, progress, view: int = 0) -> tuple:
    """(rgbd [N, R, R, 4], centre [N, 2]) of one view of every instance."""
    return render.render_instances(
        jax.random.fold_in(jax.random.key(spec.seed), 0),
        _instances(table),
        appearance.appearance_table(tuple(table.food_names)),
        spec.render,
        spec.render_chunk,
        progress,
        view=view,
    )


def render_crops(spec, table, cache: pathlib.Path | None, progress) -> tuple:
    """Crops of every instance (cached): (rgbd, centre, key, hit)."""
    key = content_hash(
        {
            "kind": "renders",
            "revision": render.RENDER_REVISION,
            "params": spec.render,
            "seed": spec.seed,
            "instances": _instances(table),
            "foods": table.food_names,
            "look": appearance.appearance_table(tuple(table.food_names)),
        }
    )
    path = None if cache is None else cache / f"renders_{key}.npz"
    if path is not None and verified(path):
        arrays = load_npz(path)
        return arrays["rgbd"], arrays["centre"], key, True
    rgbd, centre = _render_view(spec, table, progress)
    if path is not None:
        atomic_save_npz(path, rgbd=rgbd, centre=centre)
        write_checksum(path)
    return rgbd, centre, key, False


def render_extra_views(
    spec, table, render_key: str, cache: pathlib.Path | None, progress
) -> tuple[np.ndarray | None, bool]:
    """Views 1 .. V-1 of every instance (cached): (rgbd [N, V-1, R, R, 4], hit).

    None when spec.views == 1. View 0 is ``render_crops``' image, so a spec
    with one view renders and trains exactly as before views existed.
    """
    if spec.views == 1:
        return None, True
    key = content_hash({"kind": "views", "renders": render_key, "views": spec.views})
    path = None if cache is None else cache / f"views_{key}.npz"
    if path is not None and verified(path):
        return load_npz(path)["rgbd"], True
    # a handful of views, one compiled program
    extra = [_render_view(spec, table, progress, v)[0] for v in range(1, spec.views)]
    rgbd = np.stack(extra, axis=1)
    if path is not None:
        atomic_save_npz(path, rgbd=rgbd)
        write_checksum(path)
    return rgbd, False


def _skeleton(spec: FeaturizerSpec, dim: int, num_foods: int) -> spanet.SpaNet:
    cfg = spec.train
    return spanet.SpaNet(
        jax.random.key(0),
        dim,
        spec.render.resolution,
        cfg.channels,
        cfg.hidden,
        num_foods=num_foods if cfg.food_weight > 0 else 0,
    )


def _weights_bytes(net: spanet.SpaNet) -> bytes:
    buf = io.BytesIO()
    eqx.tree_serialise_leaves(buf, net)
    return buf.getvalue()


def validation_rows(
    spec, food: np.ndarray, train_rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Training rows split into (gradient rows, early-stopping rows), [N] bool each.

    ``spec.train.val_fraction`` of each food's training instances (keyed by
    ``spec.seed``, independent of the train/test split) pick the epoch; with 0
    every training row takes gradient steps and no row is held for it.
    """
    train.check_config(spec.train)
    fraction = float(spec.train.val_fraction)
    if fraction == 0.0:
        return train_rows, np.zeros_like(train_rows)
    labels = train.split_instances(
        jax.random.fold_in(jax.random.key(spec.seed), 2),
        np.asarray(food),
        train_rows,
        fraction,
    )
    val_rows = train_rows & (labels == "test")
    return train_rows & ~val_rows, val_rows


def train_width(
    spec, dim, rgbd, targets, train_rows, heldout, render_key, cache, progress
) -> tuple:
    """One trained network of width ``dim`` (cached): (net, curves, bytes, hit)."""
    num_foods = int(targets.food[train_rows].max()) + 1
    key = content_hash(
        {
            "kind": "spanet",
            "revision": train.TRAIN_REVISION,
            "renders": render_key,
            "dim": dim,
            "train": spec.train,
            "seed": spec.seed,
            "targets": targets,
            "rows": train_rows,
        }
    )
    path = None if cache is None else cache / f"spanet_d{dim}_{key}.eqx"
    curves_path = None if path is None else path.with_suffix(".npz")
    if path is not None and verified(path) and verified(curves_path):
        net = eqx.tree_deserialise_leaves(path, _skeleton(spec, dim, num_foods))
        curves = load_npz(path.with_suffix(".npz"))
        progress(spec.train.epochs)
        return (
            net,
            (curves["train_loss"], curves["heldout_mae"]),
            path.read_bytes(),
            True,
        )
    fit_rows, val_rows = validation_rows(spec, targets.food, train_rows)
    sel = jax.tree.map(lambda a: a[fit_rows], targets)
    result = train.train_spanet(
        jax.random.fold_in(jax.random.key(spec.seed), dim),
        dim,
        rgbd[fit_rows],
        sel,
        spec.train,
        heldout,
        progress,
        validation=(rgbd[val_rows], targets.success[val_rows])
        if val_rows.any()
        else None,
    )
    blob = _weights_bytes(result.net)
    if path is not None:
        atomic_write_bytes(path, blob)
        atomic_save_npz(
            curves_path,
            train_loss=result.train_loss,
            heldout_mae=result.heldout_mae,
        )
        write_checksum(path), write_checksum(curves_path)
    return result.net, (result.train_loss, result.heldout_mae), blob, False


def featurize(
    table: OutcomeTable,
    spec: FeaturizerSpec,
    cache_dir: pathlib.Path | None = None,
    progress_factory: ProgressFactory | None = None,
) -> Featurized:
    """Builds (or loads) context tables for every instance and width.

    Args:
      table: the OutcomeTable (N instances).
      spec: featurizer settings.
      cache_dir: cache root (``<cache_dir>/perception`` is used); None: no cache.
      progress_factory: ``(label, total) -> callback(n_done)`` for progress bars.

    Returns:
      Featurized (contexts per width, PCA / random-projection variants, curves).
    """
    seen = validate(spec, table)
    make = progress_factory or (lambda _label, _total: _noop)
    cache = None if cache_dir is None else pathlib.Path(cache_dir) / "perception"
    rgbd, centre, render_key, render_hit = render_crops(
        spec, table, cache, make("render", len(table.food))
    )
    extra, views_hit = render_extra_views(
        spec,
        table,
        render_key,
        cache,
        make("render views", len(table.food) * (spec.views - 1)),
    )
    rates = success_rate(table).astype(np.float32)
    split = train.split_instances(
        jax.random.fold_in(jax.random.key(spec.seed), 1),
        np.asarray(table.food),
        seen,
        spec.test_fraction,
    )
    train_rows = split == "train"
    train_foods = np.unique(np.asarray(table.food)[train_rows])
    targets = train.Targets(
        success=rates,
        endpoints=train.endpoint_targets(
            table.half_size, table.yaw, table.xy, centre, spec.render.crop_half_width
        ),
        food=np.searchsorted(train_foods, np.asarray(table.food)).astype(np.int32),
    )
    held = (split == "test") & seen
    heldout = (rgbd[held], rates[held])
    dims = tuple(sorted({int(d) for d in spec.dims}))
    nets, blobs, curves = {}, {}, {}
    hits = {"renders": render_hit}
    if extra is not None:
        hits["views"] = views_hit
    bar = make("train epochs", spec.train.epochs * len(dims))
    for d in dims:
        nets[d], curves[d], blobs[d], hits[f"spanet_d{d}"] = train_width(
            spec, d, rgbd, targets, train_rows, heldout, render_key, cache, bar
        )
    ctx_key = content_hash(
        {
            "kind": "contexts",
            "renders": render_key,
            "spec": spec,
            "rates": rates,
            "weights": {d: hashlib.sha256(b).hexdigest() for d, b in blobs.items()},
        }
    )
    folder = None if cache is None else cache / f"contexts_{ctx_key}"
    names = [f"contexts_d{d}" for d in dims]
    if spec.alternatives:
        names += [f"contexts_{v}_d{d}" for v in ("pca", "randproj") for d in dims]
    # every entry is checked (a corrupt one is set aside), then all must hold
    if folder is not None and all([verified(folder / f"{n}.npz") for n in names]):
        loaded = {n: contexts.load_contexts(folder / f"{n}.npz") for n in names}
        hits["contexts"] = True
    else:
        loaded = _build_contexts(
            spec, dims, nets, (rgbd, extra), table, seen, split, names
        )
        hits["contexts"] = False
        if folder is not None:
            for n, ctx in loaded.items():
                contexts.save_contexts(folder / f"{n}.npz", ctx)
                write_checksum(folder / f"{n}.npz")
    pick = {
        v: {d: loaded.get(f"contexts_{v}_d{d}") for d in dims}
        for v in ("pca", "randproj")
    }
    return Featurized(
        contexts={d: loaded[f"contexts_d{d}"] for d in dims},
        pca=pick["pca"] if spec.alternatives else {},
        randproj=pick["randproj"] if spec.alternatives else {},
        curves=curves,
        rgbd=rgbd,
        split=split,
        hits=hits,
        key=ctx_key,
    )


def _extra_features(net, extra: np.ndarray | None, chunk: int) -> np.ndarray | None:
    """Raw features [N, V-1, d] of the other views (None without them)."""
    if extra is None:
        return None
    n, v = extra.shape[:2]
    feats, _ = train.apply_spanet(net, extra.reshape(n * v, *extra.shape[2:]), chunk)
    return feats.reshape(n, v, -1)


def _build_contexts(spec, dims, nets, crops, table, seen, split, names) -> dict:
    rgbd, extra = crops
    train_rows = split == "train"
    out, raw, raw_extra = {}, {}, {}
    for d in dims:
        raw[d], pred = train.apply_spanet(nets[d], rgbd, spec.render_chunk)
        raw_extra[d] = _extra_features(nets[d], extra, spec.render_chunk)
        feats, views = contexts.normalise_views(raw[d], raw_extra[d], train_rows)
        out[f"contexts_d{d}"] = contexts.make_table(
            feats, table, pred, seen, split, views
        )
    if spec.alternatives:
        wide = max(dims)
        wide_pred = out[f"contexts_d{wide}"].pred_success
        variants = {
            "pca": contexts.pca_features(
                raw[wide], train_rows, dims, extra=raw_extra[wide]
            ),
            "randproj": contexts.randproj_features(
                jax.random.fold_in(jax.random.key(spec.seed), 2),
                raw[wide],
                train_rows,
                dims,
                extra=raw_extra[wide],
            ),
        }
        for v, made in variants.items():
            for d in dims:
                feats, views = made[d]
                out[f"contexts_{v}_d{d}"] = contexts.make_table(
                    feats, table, wide_pred, seen, split, views
                )
    return {n: out[n] for n in names}
