"""Featurizer network and training: shapes, brief training, unseen exclusion."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite.perception import pipeline, spanet, table, train

from .conftest import TINY_TRAIN


@pytest.mark.parametrize("dim", [1, 32])
def test_untrained_shapes(key, dim):
    net = spanet.SpaNet(key, dim, 8, channels=(4,), hidden=8)
    out = spanet.predict(net, jnp.zeros((3, 8, 8, 4), jnp.float32))
    assert net.dim == dim
    assert out.features.shape == (3, dim) and out.success_logits.shape == (3, 6)
    assert out.endpoints.shape == (3, 4) and out.food_logits.shape == (3, 0)
    assert bool(jnp.all(out.features >= 0.0))


def test_bad_network_args(key):
    with pytest.raises(ValueError, match="divisible"):
        spanet.SpaNet(key, 4, 10, channels=(4, 4))
    with pytest.raises(ValueError, match="dim"):
        spanet.SpaNet(key, 0, 8, channels=(4,))


def _targets(tbl, centre):
    rates = table.success_rate(tbl).astype(np.float32)
    ends = train.endpoint_targets(tbl.half_size, tbl.yaw, tbl.xy, centre, 0.045)
    return train.Targets(rates, ends, np.asarray(tbl.food, np.int32))


def test_briefly_trained(key, tiny_table, tiny_crops):
    rgbd, centre = tiny_crops
    tgt = _targets(tiny_table, centre)
    res = train.train_spanet(key, 4, rgbd, tgt, TINY_TRAIN, heldout=(rgbd, tgt.success))
    assert res.train_loss.shape == (TINY_TRAIN.epochs,)
    assert res.heldout_mae.shape == (TINY_TRAIN.epochs,)
    assert np.isfinite(res.train_loss).all()
    longer = train.train_spanet(key, 4, rgbd, tgt, TINY_TRAIN._replace(epochs=12))
    first, last = longer.train_loss[:2].mean(), longer.train_loss[-2:].mean()
    assert last < first - 0.1, longer.train_loss  # it learns: the loss falls
    feats, pred = train.apply_spanet(res.net, rgbd, chunk_size=16)
    assert feats.shape == (len(rgbd), 4) and pred.shape == (len(rgbd), 6)
    assert np.all((pred >= 0) & (pred <= 1))
    np.testing.assert_array_equal(res.net.in_mean.shape, (4,))


def test_scanned_epochs_equal_stepped_epochs(key, tiny_table, tiny_crops):
    """The accelerator path (one lax.scan per epoch) trains the same network."""
    rgbd, centre = tiny_crops
    tgt = _targets(tiny_table, centre)
    runs = [
        train.train_spanet(key, 4, rgbd, tgt, TINY_TRAIN, scan_epochs=scan)
        for scan in (False, True)
    ]
    np.testing.assert_allclose(runs[0].train_loss, runs[1].train_loss, rtol=1e-4)
    for a, b in zip(
        jax.tree.leaves(runs[0].net), jax.tree.leaves(runs[1].net), strict=True
    ):
        if isinstance(a, jax.Array):
            np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-5)


def test_endpoint_targets_known_answer():
    ends = train.endpoint_targets(
        np.array([[0.02, 0.01, 0.01]]),
        np.array([0.0]),
        np.array([[0.01, 0.0]]),
        np.array([[0.0, 0.0]]),
        0.04,
    )
    np.testing.assert_allclose(ends, [[0.75, 0.0, -0.25, 0.0]], atol=1e-6)


def test_early_stopping_returns_the_best_validation_epoch(key, tiny_table, tiny_crops):
    """With validation crops, the returned weights are those of the epoch with
    the lowest validation MAE, not the last epoch's."""
    rgbd, centre = tiny_crops
    tgt = _targets(tiny_table, centre)
    fit = np.arange(len(rgbd)) % 3 != 0
    sel = jax.tree.map(lambda a: a[fit], tgt)
    # validation targets opposite to the training ones: fitting moves away from
    # them, so an early epoch must win
    val = (rgbd[fit], 1.0 - sel.success)
    cfg = TINY_TRAIN._replace(epochs=6, learning_rate=0.05)
    res = train.train_spanet(key, 4, rgbd[fit], sel, cfg, validation=val)
    assert res.val_mae.shape == (cfg.epochs,)
    assert res.best_epoch == int(np.argmin(res.val_mae)) + 1 < cfg.epochs
    _, pred = train.apply_spanet(res.net, val[0], chunk_size=16)
    np.testing.assert_allclose(
        np.nanmean(np.abs(pred - val[1])), res.val_mae.min(), rtol=1e-4
    )
    last = train.train_spanet(key, 4, rgbd[fit], sel, cfg)
    assert last.best_epoch == cfg.epochs and last.val_mae.shape == (0,)
    _, pred_last = train.apply_spanet(last.net, val[0], chunk_size=16)
    assert np.nanmean(np.abs(pred_last - val[1])) > res.val_mae.min() + 1e-3


def test_dropout_keeps_the_expectation(key):
    feats = jnp.linspace(0.5, 2.0, 64)[None].repeat(4096, 0)
    dropped = train.dropout(key, feats, 0.5)
    zeroed = float(jnp.mean(dropped == 0.0))
    assert abs(zeroed - 0.5) < 0.02
    np.testing.assert_allclose(jnp.mean(dropped, 0), feats[0], atol=0.1)
    assert train.dropout(key, feats, 0.0) is feats


def test_dropout_trains_another_network_deterministically(key, tiny_table, tiny_crops):
    rgbd, centre = tiny_crops
    tgt = _targets(tiny_table, centre)
    cfg = TINY_TRAIN._replace(dropout=0.5)
    runs = [train.train_spanet(key, 4, rgbd, tgt, c) for c in (cfg, cfg, TINY_TRAIN)]
    same = jax.tree.leaves(runs[0].net), jax.tree.leaves(runs[1].net)
    for a, b in zip(*same, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(runs[0].train_loss, runs[1].train_loss)
    assert not np.allclose(runs[0].train_loss, runs[2].train_loss)
    with pytest.raises(ValueError, match="dropout"):
        train.train_spanet(key, 4, rgbd, tgt, TINY_TRAIN._replace(dropout=1.0))


def test_validation_rows_split_training_rows_only(key):
    food = np.repeat(np.arange(3), 8)
    train_rows = np.arange(food.size) % 4 != 0
    spec = pipeline.FeaturizerSpec(train=TINY_TRAIN._replace(val_fraction=0.34))
    fit, val = pipeline.validation_rows(spec, food, train_rows)
    assert not np.any(fit & val)
    np.testing.assert_array_equal(fit | val, train_rows)
    for f in range(3):
        assert np.sum(val & (food == f)) == 2  # round(0.34 * 6)
    fit0, val0 = pipeline.validation_rows(
        spec._replace(train=TINY_TRAIN), food, train_rows
    )
    np.testing.assert_array_equal(fit0, train_rows)
    assert not val0.any()
    with pytest.raises(ValueError, match="val_fraction"):
        pipeline.validation_rows(
            spec._replace(train=TINY_TRAIN._replace(val_fraction=1.0)),
            food,
            train_rows,
        )


def test_split_excludes_unseen(key):
    food = np.repeat(np.arange(3), 8)
    seen = food != 1
    split = train.split_instances(key, food, seen, 0.25)
    assert np.all(split[~seen] == "test")
    for f in (0, 2):
        assert np.sum((food == f) & (split == "test")) == 2
    again = train.split_instances(key, food, seen, 0.25)
    np.testing.assert_array_equal(split, again)
    with pytest.raises(ValueError, match="test_fraction"):
        train.split_instances(key, food, seen, 1.0)


def test_augment_moves_endpoints_with_image():
    img = jnp.zeros((8, 8, 4), jnp.float32).at[1, 6, 0].set(1.0)  # row y=1, col x=6
    u = (np.arange(8) + 0.5) / 8 * 2 - 1
    ends = jnp.array([u[6], u[1], 0.0, 0.0], jnp.float32)
    for seed in range(8):
        out, pts = train._augment(jax.random.key(seed), img, ends)
        row, col = np.unravel_index(np.argmax(np.asarray(out[..., 0])), (8, 8))
        np.testing.assert_allclose(pts[:2], [u[col], u[row]], atol=1e-6)
