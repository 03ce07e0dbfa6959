"""Perception: ray-cast RGB-D crops of food instances and SPANet-style features.

The names below load on first use, so that `mjx_bite.perception.table` and
`mjx_bite.perception.contexts` import without the renderer (and MuJoCo).
"""

import importlib

_EXPORTS = {
    "ContextTable": "contexts",
    "load_contexts": "contexts",
    "save_contexts": "contexts",
    "Featurized": "pipeline",
    "FeaturizerSpec": "pipeline",
    "featurize": "pipeline",
    "RenderParams": "render",
    "render_instances": "render",
    "SpaNet": "spanet",
    "TrainConfig": "train",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'mjx_bite.perception' has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
