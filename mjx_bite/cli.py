"""`mjx-bite <stage> --config=FILE [--config.x.y=value ...] --out DIR`.

Stages: simulate, featurize, sweep, protocol, paper. Config files are ml_collections
get_config() files (a 'file.py:variant' suffix picks a variant); dotted overrides
are checked against the locked config, so a mistyped key is an error. Defaults are
resolved from the repository root.
"""

from __future__ import annotations

import importlib
import os
import pathlib
import sys

STAGES = {
    "simulate": "configs/sim.py",
    "featurize": "configs/featurizer.py",
    "sweep": "sweeps/smoke.py",
    "protocol": "configs/protocol.py",
    "paper": "configs/paper.py",
}
USAGE = (
    "usage: mjx-bite {" + ",".join(STAGES) + "} [--config=FILE[:variant]] "
    "[--config.key=value ...] --out DIR [--cache-dir DIR] [--gif]\n"
)


def _normalise_argv(argv: list[str]) -> list[str]:
    """Accepts --cache-dir as well as --cache_dir; resolves --config's path."""
    from mjx_bite.configs_loader import resolve_config_path

    out = []
    for arg in argv:
        if arg.startswith("--cache-dir"):
            arg = "--cache_dir" + arg[len("--cache-dir") :]
        if arg.startswith("--config=") and "." not in arg.split("=", 1)[0][2:]:
            spec = arg.split("=", 1)[1]
            path, variant = resolve_config_path(spec)
            arg = "--config=" + str(path) + (f":{variant}" if variant else "")
        out.append(arg)
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = list(sys.argv if argv is None else argv)
    if len(argv) < 2 or argv[1] in ("-h", "--help", "help"):
        sys.stdout.write(USAGE)
        return 0 if len(argv) >= 2 else 2
    stage = argv[1]
    if stage not in STAGES:
        sys.stderr.write(f"mjx-bite: unknown stage {stage!r}\n{USAGE}")
        return 2
    from absl import flags
    from ml_collections import config_flags

    from mjx_bite.configs_loader import REPO_ROOT
    from mjx_bite.io import cache_root, enable_compilation_cache

    fv = flags.FlagValues()
    saved_argv = sys.argv
    try:
        # config_flags reads overrides from sys.argv while defining the flag.
        sys.argv = [argv[0], *_normalise_argv(argv[2:])]
        config_flags.DEFINE_config_file(
            "config",
            str(REPO_ROOT / STAGES[stage]),
            "config file",
            flag_values=fv,
            lock_config=True,
        )
        flags.DEFINE_string("out", None, "output folder", flag_values=fv)
        flags.DEFINE_string("cache_dir", None, "cache folder", flag_values=fv)
        flags.DEFINE_bool(
            "gif", False, "simulate: also write an animation", flag_values=fv
        )
        flags.DEFINE_bool("debug", False, "print full tracebacks", flag_values=fv)
        flags.DEFINE_bool(
            "distributed",
            False,
            "call jax.distributed.initialize() first (one process per host)",
            flag_values=fv,
        )
        fv(sys.argv)
        config = fv.config
    except (flags.Error, ValueError, KeyError, AttributeError, TypeError) as err:
        message = " ".join(str(err).replace("\\n", " ").replace("\\'", "").split())
        message = message.strip("'\"")
        if " " not in message:  # a bare field name: an override the config lacks
            message = (
                f"the config has no field {message!r} (a mistyped override? the "
                "config file fixes the fields)"
            )
        sys.stderr.write(f"mjx-bite {stage}: {message}\n")
        return 2
    finally:
        sys.argv = saved_argv
    if not fv.out:
        sys.stderr.write(f"mjx-bite {stage}: --out DIR is required\n")
        return 2
    out_dir = pathlib.Path(fv.out)
    cache_dir = cache_root(fv.cache_dir)
    enable_compilation_cache(cache_dir)
    if fv.distributed:
        import jax

        jax.distributed.initialize()  # reads the cluster's environment (SLURM, ...)
        if jax.process_index() != 0:
            # Every process computes (and holds every result); only the first
            # writes outputs, the others run with no output folder at all.
            out_dir = None
    module = importlib.import_module(f"mjx_bite.commands.{stage}")
    extra = {"gif": fv.gif} if stage in ("simulate", "paper") else {}
    try:
        module.run(config, out_dir, cache_dir, **extra)
    except ValueError as err:
        if fv.debug or os.environ.get("MJX_BITE_DEBUG"):
            raise
        sys.stderr.write(f"mjx-bite {stage}: {err}\n")
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
