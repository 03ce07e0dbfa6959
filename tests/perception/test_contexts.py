"""Context tables: normalisation, variants, metrics, files, caches, command."""

import numpy as np
import pytest

from mjx_bite.perception import contexts, pipeline
from tests.modules import REPO, load_module

from .conftest import TINY_TRAIN, tiny_spec


def test_normalise_and_variants(key):
    x = np.abs(np.random.default_rng(0).normal(size=(30, 16)))
    train = np.arange(30) < 20
    z = contexts.normalise(x, train)
    np.testing.assert_allclose(np.linalg.norm(z[train], axis=1).mean(), 1.0, rtol=1e-5)
    pca = contexts.pca_features(x, train, (4, 16))
    assert pca[4][0].shape == (30, 4) and pca[16][0].shape == (30, 16)  # 16 < 20 ok
    assert pca[4][1].shape == (30, 1, 4)  # one view: the features themselves
    big = contexts.pca_features(
        np.abs(np.random.default_rng(1).normal(size=(30, 40))), train, (32,)
    )
    assert big[32][0].shape == (30, 32) and np.isfinite(big[32][0]).all()  # d > rows
    r1 = contexts.randproj_features(key, x, train, (8,))
    r2 = contexts.randproj_features(key, x, train, (8,))
    np.testing.assert_array_equal(r1[8][0], r2[8][0])
    with pytest.raises(ValueError, match="exceeds"):
        contexts.pca_features(x, train, (17,))


def test_views_share_view_zeros_transform(key):
    """Other views go through view 0's scale, centring and projection, and adding
    views leaves view 0's features bitwise as they were."""
    rng = np.random.default_rng(2)
    x = np.abs(rng.normal(size=(30, 16)))
    extra = np.abs(rng.normal(size=(30, 2, 16)))
    train = np.arange(30) < 20
    first, views = contexts.normalise_views(x, extra, train)
    np.testing.assert_array_equal(first, contexts.normalise(x, train))
    assert views.shape == (30, 3, 16)
    np.testing.assert_array_equal(views[:, 0], first)
    scale = contexts.norm_scale(x, train)
    np.testing.assert_allclose(views[:, 1:], extra * scale, rtol=1e-6)
    # A view equal to view 0 maps to the same context in every variant.
    same = np.stack([x, x], axis=1)
    for variant in (
        contexts.pca_features(x, train, (4,), extra=same),
        contexts.randproj_features(key, x, train, (4,), extra=same),
    ):
        feats, views = variant[4]
        np.testing.assert_allclose(views[:, 1], feats, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(views[:, 2], feats, rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(
        contexts.pca_features(x, train, (4,), extra=same)[4][0],
        contexts.pca_features(x, train, (4,))[4][0],
    )


def _ctx(features, food, split, pred):
    n = len(food)
    return contexts.ContextTable(
        features=np.asarray(features, np.float32),
        food=np.asarray(food),
        background=np.full(n, "isolated"),
        instance=np.arange(n),
        seen=np.ones(n, bool),
        split=np.asarray(split),
        pred_success=pred,
        views=np.asarray(features, np.float32)[:, None],
    )


def test_metrics_known_answers():
    food = np.array(["a", "a", "a", "b", "b", "b"])
    split = np.array(["train", "train", "test"] * 2)
    feats = np.array([[1, 0], [1, 0.1], [0.9, 0], [0, 1], [0.1, 1], [0, 0.9]])
    rates = np.zeros((6, 6), np.float32)
    rates[:, 0] = [1, 0, 1, 0, 0, 0]
    rates[:, 5] = [0, 0, 0, 1, 1, 1]
    pred = np.zeros((6, 6), np.float32)
    pred[:3, 0] = 1.0
    pred[3:, 5] = 1.0
    ctx = _ctx(feats, food, split, pred)
    assert contexts.probe_accuracy(ctx) == 1.0
    mae, mae_food = contexts.heldout_mae(ctx, rates)
    assert mae == 0.0 and mae_food == pytest.approx(0.5 / 6 / 2)
    rows = contexts.baseline_rows(ctx, rates, dim=2)
    assert [r["food"] for r in rows] == ["a", "b"]
    assert rows[0]["expected_success"] == pytest.approx(2 / 3)
    assert rows[1]["expected_success"] == 1.0 and rows[1]["oracle_success"] == 1.0


def test_save_load_roundtrip(tmp_path):
    ctx = _ctx(np.eye(3), ["a", "b", "c"], ["train"] * 3, np.zeros((3, 6), np.float32))
    contexts.save_contexts(tmp_path / "c.npz", ctx)
    back = contexts.load_contexts(tmp_path / "c.npz")
    for f in contexts.ContextTable._fields:
        np.testing.assert_array_equal(getattr(back, f), getattr(ctx, f))
    assert back.food.dtype.kind == "U"


def test_featurize_caches_and_excludes_unseen(tiny_table, tmp_path):
    spec = tiny_spec()
    first = pipeline.featurize(tiny_table, spec, tmp_path)
    assert not any(first.hits.values())
    for d in spec.dims:
        ctx = first.contexts[d]
        assert ctx.features.shape == (len(tiny_table.food), d)
        assert np.isfinite(ctx.features).all()
        assert first.pca[d].features.shape == ctx.features.shape
        assert first.randproj[d].features.shape == ctx.features.shape
        unseen = ctx.food == "banana_ripe"
        assert unseen.any() and not ctx.seen[unseen].any()
        assert np.all(ctx.split[unseen] == "test")
    again = pipeline.featurize(tiny_table, spec, tmp_path)  # cache hit everywhere
    assert all(again.hits.values())
    for d in spec.dims:
        np.testing.assert_array_equal(
            again.contexts[d].features, first.contexts[d].features
        )
    changed = pipeline.featurize(
        tiny_table, spec._replace(train=spec.train._replace(epochs=1)), tmp_path
    )
    assert changed.hits["renders"] and not changed.hits["contexts"]
    assert not any(v for k, v in changed.hits.items() if k.startswith("spanet"))

    # unseen crops never reach training: garbage there leaves every network and
    # every seen instance's features unchanged (no cache: fresh training)
    no_cache = pipeline.featurize(tiny_table, spec, None)
    for d in spec.dims:  # same key, fresh training: same features
        np.testing.assert_allclose(
            no_cache.contexts[d].features, first.contexts[d].features, atol=1e-6
        )
        ctx = first.contexts[d]
        means = [ctx.features[ctx.food == f].mean(0) for f in np.unique(ctx.food)]
        assert np.ptp(np.stack(means), axis=0).max() > 0  # foods differ
    unseen = first.contexts[4].food == "banana_ripe"
    spoiled = no_cache.rgbd.copy()
    spoiled[unseen] = 0.5
    orig = pipeline.render_crops

    def fake_render(spec_, table_, cache_, progress_):
        rgbd, centre, key, hit = orig(spec_, table_, cache_, progress_)
        return spoiled, centre, key, hit

    pipeline.render_crops = fake_render
    try:
        other = pipeline.featurize(tiny_table, spec, None)
    finally:
        pipeline.render_crops = orig
    for d in spec.dims:
        np.testing.assert_allclose(
            other.contexts[d].features[~unseen],
            no_cache.contexts[d].features[~unseen],
            atol=1e-6,
        )


def test_views_are_new_contexts_of_the_same_items(tiny_table, tmp_path):
    """Extra views are featurized by the networks trained on view 0: view 0 and
    every network stay as with one view, the other views are distinct contexts."""
    one = pipeline.featurize(tiny_table, tiny_spec(), None)
    three = pipeline.featurize(tiny_table, tiny_spec(views=3), tmp_path)
    assert not three.hits["views"]
    for d in (4, 8):
        for tables in ("contexts", "pca", "randproj"):
            ctx, base = getattr(three, tables)[d], getattr(one, tables)[d]
            assert ctx.views.shape == (len(tiny_table.food), 3, d)
            np.testing.assert_array_equal(ctx.views[:, 0], ctx.features)
            np.testing.assert_allclose(ctx.features, base.features, atol=1e-6)
            assert np.isfinite(ctx.views).all()
            gap = np.abs(ctx.views[:, 1:] - ctx.views[:, :1]).max(axis=(1, 2))
            assert gap.max() > 0  # tiny ReLU nets map some crops to all zeros
        np.testing.assert_array_equal(
            one.contexts[d].views[:, 0], one.contexts[d].features
        )
        assert one.contexts[d].views.shape[1] == 1
    extra, hit = pipeline.render_extra_views(
        tiny_spec(views=3), tiny_table, "k", None, lambda n: None
    )
    assert extra.shape == (len(tiny_table.food), 2) + one.rgbd.shape[1:] and not hit
    for v in range(2):  # every item is seen anew in each view
        assert np.all(np.abs(extra[:, v] - one.rgbd).max(axis=(1, 2, 3)) > 0)
    assert np.abs(extra[:, 1] - extra[:, 0]).max() > 0
    again = pipeline.featurize(tiny_table, tiny_spec(views=3), tmp_path)
    assert again.hits["views"] and again.hits["contexts"]
    np.testing.assert_array_equal(again.contexts[8].views, three.contexts[8].views)
    with pytest.raises(ValueError, match="views"):
        pipeline.validate(tiny_spec(views=0), tiny_table)


def test_bad_spec(tiny_table):
    with pytest.raises(ValueError, match="unseen foods"):
        pipeline.validate(tiny_spec(unseen=("durian",)), tiny_table)
    with pytest.raises(ValueError, match="every food is unseen"):
        pipeline.validate(tiny_spec(unseen=tiny_table.food_names), tiny_table)
    with pytest.raises(ValueError, match="dims"):
        pipeline.validate(tiny_spec(dims=(0,)), tiny_table)
    with pytest.raises(ValueError, match="val_fraction"):
        bad = TINY_TRAIN._replace(val_fraction=-0.1)
        pipeline.validate(tiny_spec(train=bad), tiny_table)
    with pytest.raises(ValueError, match="dropout"):
        pipeline.validate(
            tiny_spec(train=TINY_TRAIN._replace(dropout=-0.5)), tiny_table
        )


def _config(variant=None):
    path = REPO / "configs" / "featurizer.py"
    return load_module(path, "featurizer_cfg").get_config(variant)


def test_linear_probe_reads_linear_signal_and_skips_invalid_rows():
    rng = np.random.default_rng(3)
    n = 60
    feats = rng.normal(size=(n, 3))
    weights = rng.uniform(-0.1, 0.1, size=(3, 6))
    rates = (0.5 + feats @ weights).astype(np.float64)  # exactly linear, in (0, 1)
    split = np.where(np.arange(n) % 3 == 0, "test", "train")
    food = np.array(["a", "b"] * (n // 2))
    ctx = _ctx(feats, food, split, np.zeros((n, 6), np.float32))
    assert contexts.heldout_linear_mae(ctx, rates, reg=1e-9) < 1e-5
    # a row with no valid seed is left out of the fit, not spread as NaN
    rates_nan = rates.copy()
    rates_nan[1] = np.nan
    assert contexts.heldout_linear_mae(ctx, rates_nan, reg=1e-9) < 1e-5
    # the same fit defines the sweeps' best linear policy
    from mjx_bite.envs.table import best_linear_loss

    fit = np.flatnonzero(split == "train")
    loss = 1.0 - rates
    chosen = best_linear_loss(feats, loss, fit, reg=1e-9)
    np.testing.assert_allclose(chosen, loss.min(axis=1), atol=1e-6)
    # a constant target carries no signal in the features: the fit is the mean
    flat = np.full((n, 6), 0.25)
    assert contexts.heldout_linear_mae(ctx, flat) < 1e-3


def test_config_variants():
    cfg = _config()
    assert tuple(cfg.unseen) == ("banana", "banana_unripe", "banana_ripe")
    assert tuple(cfg.dims) == (32, 64, 128, 256, 512, 1024, 2048)
    assert "num_instances" in cfg.sim
    assert tuple(_config("paper").unseen) == ("banana", "apple", "grape")


def test_command_writes_files(tiny_table, tmp_path):
    from mjx_bite.commands import featurize
    from tests.conftest import assert_figure

    cfg = _config()
    spec = tiny_spec()
    cfg.dims, cfg.unseen, cfg.render_chunk = spec.dims, spec.unseen, spec.render_chunk
    cfg.render.resolution = spec.render.resolution
    cfg.train.update(dict(epochs=2, batch_size=8, channels=(4,), hidden=8))
    out = tmp_path / "out"
    featurize.run(cfg, out, tmp_path / "cache", tiny_table)
    for d in spec.dims:
        for name in (f"contexts_d{d}", f"contexts_pca_d{d}", f"contexts_randproj_d{d}"):
            ctx = contexts.load_contexts(out / f"{name}.npz")
            assert ctx.features.shape == (len(tiny_table.food), d)
            assert ctx.features.dtype == np.float32 and ctx.pred_success.shape[1] == 6
    header = (out / "baseline.csv").read_text().splitlines()[0]
    assert header == "food,dim,expected_success,oracle_success"
    import pandas as pd

    metrics = pd.read_csv(out / "metrics.csv")
    spanet = metrics.variant == "spanet"
    assert metrics.mae_net[spanet].notna().all()
    assert metrics.mae_net[~spanet].isna().all()
    assert metrics.mae_linear.between(0.0, 1.0).all()
    for name in ("metrics.csv", "config.json"):
        assert (out / name).exists()
    assert_figure(out / "training_curves.png", width=1100, height=440)  # 10x4 in
    # 6 crops a row, 1.6 x 1.8 in each at dpi 110; every food has enough instances
    cells = len(set(tiny_table.food.tolist())) * int(cfg.examples_per_food)
    assert_figure(out / "example_crops.png", 1056, 198 * -(-cells // 6))
