"""Shared helper: import a file that is not part of a package (a script, a config)."""

import importlib.util
import pathlib
import types

REPO = pathlib.Path(__file__).resolve().parents[1]


def load_module(path: pathlib.Path, name: str) -> types.ModuleType:
    """The module at path, executed under name (not added to sys.modules)."""
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
