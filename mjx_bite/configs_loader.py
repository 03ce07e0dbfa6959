"""Loads get_config() files by path, with an optional ':variant' suffix."""

from __future__ import annotations

import importlib.util
import pathlib
import sys
from collections.abc import Sequence

from ml_collections import ConfigDict

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent


def resolve_config_path(spec: str) -> tuple[pathlib.Path, str | None]:
    """Splits 'file.py:variant' and finds the file (cwd first, then the repo root)."""
    path, _, variant = spec.partition(":")
    candidate = pathlib.Path(path).expanduser()
    if not candidate.is_absolute() and not candidate.exists():
        candidate = REPO_ROOT / path
    if not candidate.exists():
        raise ValueError(
            f"config file not found: {path!r} (looked in . and {REPO_ROOT})"
        )
    return candidate.resolve(), (variant or None)


def load_config_file(spec: str) -> ConfigDict:
    """Imports the file, calls get_config(variant) (or get_config()), locks it."""
    cfg = _import_config(*resolve_config_path(spec))
    cfg.lock()
    return cfg


def load_with_overrides(spec: str, overrides: Sequence[str] = ()) -> ConfigDict:
    """A config file with `--config.x.y=value` overrides, locked.

    The overrides are parsed by ml_collections' own config flag (the CLI's
    parser), so a mistyped key is an error; scripts pass on the
    `--config.` arguments their argparse left unknown.
    """
    from absl import flags
    from ml_collections import config_flags

    path, variant = resolve_config_path(spec)
    argv = ["config", *overrides]
    bad = [a for a in overrides if not a.startswith("--config.")]
    if bad:
        raise ValueError(f"not config overrides (--config.KEY=VALUE): {bad}")
    fv = flags.FlagValues()
    saved, sys.argv = sys.argv, argv  # config_flags reads sys.argv when defined
    try:
        config_flags.DEFINE_config_file(
            "config",
            str(path) + (f":{variant}" if variant else ""),
            flag_values=fv,
            lock_config=True,
        )
        fv(argv)
    finally:
        sys.argv = saved
    return fv.config


def _import_config(path: pathlib.Path, variant: str | None) -> ConfigDict:
    module = _import_module(path)
    return module.get_config(variant) if variant else module.get_config()


def _import_module(path: pathlib.Path):
    module_name = f"_mjx_bite_config_{abs(hash(str(path)))}"
    module_spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[module_name] = module
    module_spec.loader.exec_module(module)
    return module


def load_sibling(
    this_file: str, relative: str, variant: str | None = None
) -> ConfigDict:
    """For config files: load another config file relative to this one's folder.

    Example (in sweeps/smoke.py): load_sibling(__file__, "../configs/bandit.py").
    """
    path = (pathlib.Path(this_file).resolve().parent / relative).resolve()
    return _import_config(path, variant)


def load_sibling_module(this_file: str, relative: str):
    """For config files: the module of another config file (to share constants)."""
    return _import_module(
        (pathlib.Path(this_file).resolve().parent / relative).resolve()
    )
