"""Perception: ray-cast RGB-D crops of food instances and SPANet-style features."""

from mjx_bite.perception.contexts import ContextTable, load_contexts, save_contexts
from mjx_bite.perception.pipeline import Featurized, FeaturizerSpec, featurize
from mjx_bite.perception.render import RenderParams, render_instances
from mjx_bite.perception.spanet import SpaNet
from mjx_bite.perception.train import TrainConfig

__all__ = [
    "ContextTable",
    "Featurized",
    "FeaturizerSpec",
    "RenderParams",
    "SpaNet",
    "TrainConfig",
    "featurize",
    "load_contexts",
    "render_instances",
    "save_contexts",
]
