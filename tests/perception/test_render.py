"""Rendering: shapes, value ranges, determinism, appearance table."""

import jax
import numpy as np
import pytest

from mjx_bite.perception import appearance, pipeline, render

from .conftest import CHUNK, TINY_RENDER


def test_shapes_and_ranges(tiny_table, tiny_crops):
    rgbd, centre = tiny_crops
    n, res = len(tiny_table.food), TINY_RENDER.resolution
    assert rgbd.shape == (n, res, res, 4) and rgbd.dtype == np.float32
    assert centre.shape == (n, 2)
    assert np.isfinite(rgbd).all()
    assert rgbd[..., :3].min() >= 0.0 and rgbd[..., :3].max() <= 1.0
    depth = rgbd[..., 3]
    # camera 0.30 m up; items are a few cm tall; noise is ~1 mm
    assert depth.min() > 0.2 and depth.max() < TINY_RENDER.camera_height + 0.01


def test_item_is_visible(tiny_crops):
    rgbd, _ = tiny_crops
    depth = rgbd[..., 3]
    # the centre pixels sit on the item, at least a few mm above the plate
    res = depth.shape[1]
    mid = depth[:, res // 2 - 1 : res // 2 + 1, res // 2 - 1 : res // 2 + 1].min((1, 2))
    assert np.all(mid < TINY_RENDER.camera_height - 0.004)


def test_deterministic_per_key(tiny_table, tiny_crops):
    look = appearance.appearance_table(tiny_table.food_names)
    inst = pipeline._instances(tiny_table)
    again, _ = render.render_instances(
        jax.random.key(0), inst, look, TINY_RENDER, CHUNK
    )
    np.testing.assert_array_equal(again, tiny_crops[0])
    other, _ = render.render_instances(
        jax.random.key(1), inst, look, TINY_RENDER, CHUNK
    )
    assert not np.allclose(other, tiny_crops[0])


@pytest.mark.slow
def test_chunk_size_does_not_change_crops(tiny_table, tiny_crops):
    look = appearance.appearance_table(tiny_table.food_names)
    inst = pipeline._instances(tiny_table)
    small, _ = render.render_instances(jax.random.key(0), inst, look, TINY_RENDER, 5)
    # float32 reassociation across batch sizes; shading amplifies it a little
    np.testing.assert_allclose(small, tiny_crops[0], atol=2e-3)


def test_bad_input(tiny_table):
    with pytest.raises(ValueError, match="no appearance"):
        appearance.appearance_table(("apple", "durian"))
    look = appearance.appearance_table(tiny_table.food_names)
    inst = pipeline._instances(tiny_table)
    with pytest.raises(ValueError, match="chunk_size"):
        render.render_instances(jax.random.key(0), inst, look, TINY_RENDER, 0)
    bad = inst._replace(food=inst.food + 10)
    with pytest.raises(ValueError, match="appearance table"):
        render.render_instances(jax.random.key(0), bad, look, TINY_RENDER, CHUNK)


def test_bananas_alike_but_not_identical():
    look = appearance.appearance_table(("banana_unripe", "banana_ripe", "carrot"))
    diff_banana = np.abs(look.base_rgb[0] - look.base_rgb[1]).max()
    diff_carrot = np.abs(look.base_rgb[0] - look.base_rgb[2]).max()
    assert 0.0 < diff_banana < 0.15 < diff_carrot
    assert look.spot_density[1] > look.spot_density[0]  # ripe is more spotted
