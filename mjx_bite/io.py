"""Atomic file writes, provenance records, cache locations and content hashes.

The reads and writes made through these helpers are timed (`io_seconds`), so a
stage can report its I/O apart from its compute (commands/paper.py stage.json).
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import logging
import os
import pathlib
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from importlib import metadata
from typing import Any

import numpy as np

from mjx_bite.constants import VERSION as PACKAGE_VERSION

log = logging.getLogger(__name__)
_TRACKED_PACKAGES = (
    "mjx_bite",
    "jax",
    "jaxlib",
    "mujoco",
    "mujoco-mjx",
    "numpy",
    "optax",
    "equinox",
    "ml_collections",
    "pandas",
)

# seconds this process spent in the file reads and writes below; a nested timed
# call (atomic_save_npz -> atomic_write_bytes) counts once, in the outermost
_IO = dict(seconds=0.0, depth=0)


def io_seconds() -> float:
    """Seconds this process has spent reading and writing files through this module.

    A caller's share of it is the difference across its work (stage.json).
    """
    return _IO["seconds"]


def _timed(fn: Callable) -> Callable:
    @functools.wraps(fn)
    def timed(*args, **kwargs):
        _IO["depth"] += 1
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            _IO["depth"] -= 1
            if _IO["depth"] == 0:
                _IO["seconds"] += time.perf_counter() - start

    return timed


@_timed
def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> pathlib.Path:
    """Writes data to a temp file beside `path`, then renames it into place."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> pathlib.Path:
    """Text version of atomic_write_bytes (UTF-8)."""
    return atomic_write_bytes(path, text.encode("utf-8"))


@_timed
def atomic_save_npz(path: str | os.PathLike, **arrays: Any) -> pathlib.Path:
    """np.savez_compressed into a temp file, then renamed into place."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


@_timed
def load_npz(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Loads every array of an npz file into memory."""
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def _checksum_path(path: pathlib.Path) -> pathlib.Path:
    return path.with_name(path.name + ".sha256")


@_timed
def _file_digest(path: pathlib.Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_checksum(path: str | os.PathLike) -> pathlib.Path:
    """Records the sha256 of a cache entry beside it (PATH.sha256), atomically.

    Write it after the entry: an entry without its checksum (a crash between
    the two writes) reads as corrupt and is recomputed.
    """
    path = pathlib.Path(path)
    return atomic_write_text(_checksum_path(path), _file_digest(path) + "\n")


def verified(path: str | os.PathLike) -> bool:
    """Whether a cache entry exists and matches its recorded checksum.

    A corrupt entry (truncated or altered) is reported, set aside as
    PATH.corrupt and treated as missing, so the caller recomputes it; an entry
    without a checksum (from before entries carried one) is recomputed too.
    """
    path = pathlib.Path(path)
    if not path.exists():
        return False
    sidecar = _checksum_path(path)
    if not sidecar.exists():  # written before entries carried a checksum
        log.info("cache entry %s has no checksum: recomputing it", path)
        return False  # the recomputed entry replaces it
    try:
        ok = sidecar.read_text().strip() == _file_digest(path)
    except OSError:
        ok = False
    if not ok:
        aside = path.with_name(path.name + ".corrupt")
        log.warning("corrupt cache entry %s: set aside as %s, recomputing", path, aside)
        os.replace(path, aside)
        sidecar.unlink(missing_ok=True)
    return ok


def cache_root(cache_dir: str | os.PathLike | None = None) -> pathlib.Path:
    """${XDG_CACHE_HOME:-~/.cache}/mjx_bite unless `cache_dir` says otherwise."""
    if cache_dir:
        return pathlib.Path(cache_dir).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")
    return pathlib.Path(base) / "mjx_bite"


def enable_compilation_cache(
    cache_dir: str | os.PathLike | None = None,
    folder: str | os.PathLike | None = None,
    min_compile_seconds: float = 1.0,
) -> pathlib.Path:
    """JAX's persistent compilation cache, in cache_root(cache_dir)/jax.

    The CLI and the scripts call this once, before their first compile.

    Args:
      cache_dir: the project's cache root (default: cache_root()).
      folder: the compile cache's folder instead of <cache root>/jax.
      min_compile_seconds: programs that compile faster are not stored.
    """
    import jax

    path = pathlib.Path(folder) if folder else cache_root(cache_dir) / "jax"
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", min_compile_seconds)
    return path


def _canonical(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, tuple | list):
        return [_canonical(v) for v in obj]
    if hasattr(obj, "_asdict"):
        return _canonical(obj._asdict())
    if isinstance(obj, np.ndarray | np.generic) or type(obj).__module__.startswith(
        "jax"
    ):
        arr = np.asarray(obj)
        digest = hashlib.sha256(np.ascontiguousarray(arr).tobytes()).hexdigest()
        return {"dtype": str(arr.dtype), "shape": list(arr.shape), "sha256": digest}
    if isinstance(obj, float | int | str | bool) or obj is None:
        return obj
    text = repr(obj)
    if " at 0x" in text:  # an address would make the key differ run to run
        raise TypeError(f"a {type(obj).__name__} has no stable content hash")
    return text


def content_hash(obj: Any, length: int = 16) -> str:
    """Stable hex digest of json-able / numpy content plus the package version."""
    payload = json.dumps(
        {"version": PACKAGE_VERSION, "content": _canonical(obj)}, sort_keys=True
    )
    return hashlib.sha256(payload.encode()).hexdigest()[:length]


def git_commit() -> str:
    """The repository's HEAD commit (with '+dirty' if modified), or 'unknown'."""
    root = pathlib.Path(__file__).resolve().parent.parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()

    try:
        dirty = git("status", "--porcelain", "--untracked-files=no")
        return git("rev-parse", "HEAD") + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def package_versions() -> dict[str, str]:
    """Installed versions of the packages that determine results."""
    out = {"python": platform.python_version()}
    for name in _TRACKED_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def write_provenance(out_dir: str | os.PathLike, config: Any = None) -> None:
    """Writes config.json (the resolved config) and provenance.json into out_dir.

    Args:
      out_dir: output folder (created if missing).
      config: a ConfigDict (anything with to_json), a mapping, or None.
    """
    out_dir = pathlib.Path(out_dir)
    if config is not None:
        text = (
            config.to_json(indent=2)
            if hasattr(config, "to_json")
            else json.dumps(config, indent=2, default=str)
        )
        atomic_write_text(out_dir / "config.json", text + "\n")
    record = {
        "git_commit": git_commit(),
        "versions": package_versions(),
        "command": sys.argv,
        "platform": platform.platform(),
    }
    try:
        import jax

        record["devices"] = [str(d) for d in jax.devices()]
    except Exception:  # noqa: BLE001 - provenance must never fail a run
        pass
    atomic_write_text(out_dir / "provenance.json", json.dumps(record, indent=2) + "\n")
