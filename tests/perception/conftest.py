"""Tiny shared fixtures for perception tests (few foods, few pixels, tiny nets)."""

import jax
import numpy as np
import pytest

from mjx_bite.perception import pipeline, render, synthetic, train

FOODS = ("apple", "banana_ripe", "carrot", "grape")
TINY_RENDER = render.RenderParams(resolution=8, crop_half_width=0.045)
TINY_TRAIN = train.TrainConfig(
    epochs=2, batch_size=8, channels=(4,), hidden=8, food_weight=1.0, dropout=0.0
)
CHUNK = 16


def tiny_spec(**changes) -> pipeline.FeaturizerSpec:
    spec = pipeline.FeaturizerSpec(
        dims=(4, 8),
        unseen=("banana_ripe",),
        render=TINY_RENDER,
        train=TINY_TRAIN,
        render_chunk=CHUNK,
    )
    return spec._replace(**changes)


@pytest.fixture(scope="session")
def tiny_table():
    # 4 foods x 3 backgrounds x 2 instances = 24 rows
    return synthetic.synthetic_table(0, FOODS, instances_per_cell=2, num_seeds=4)


@pytest.fixture(scope="session")
def tiny_crops(tiny_table):
    look = pipeline.appearance.appearance_table(tiny_table.food_names)
    inst = pipeline._instances(tiny_table)
    rgbd, centre = render.render_instances(
        jax.random.key(0), inst, look, TINY_RENDER, CHUNK
    )
    return np.asarray(rgbd), np.asarray(centre)
