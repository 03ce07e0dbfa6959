"""Python API above the core: a sweep config -> environment -> engine -> tables.

This is where a ConfigDict becomes typed values; the engine (sweep.py) never sees one.
"""

from __future__ import annotations

import inspect
import os
import pathlib
from collections.abc import Callable
from typing import Any

import jax
import numpy as np
import pandas as pd
from ml_collections import ConfigDict

from mjx_bite import bandits
from mjx_bite.analysis.tables import row_label, summarize_points, to_markdown
from mjx_bite.envs.synthetic import make_synthetic
from mjx_bite.io import atomic_save_npz, atomic_write_text, cache_root, write_provenance
from mjx_bite.run import Env, log_checkpoints, run_baselines
from mjx_bite.sweep import build_grid, learner_keys, run_grid

REPO_ROOT = pathlib.Path(__file__).resolve().parent.parent

# env name -> builder(env_config, dim, num_arms, cache_dir, horizon)
#   -> (Env, params, prior or None)
ENV_BUILDERS: dict[str, Callable[..., tuple[Env, Any, Any]]] = {}


def register_env(name: str):
    """Decorator adding an environment builder to ENV_BUILDERS."""

    def wrap(fn):
        ENV_BUILDERS[name] = fn
        return fn

    return wrap


@register_env("synthetic")
def _build_synthetic(env_cfg: ConfigDict, dim: int, num_arms: int, cache_dir, horizon):
    del cache_dir, horizon
    env, params = make_synthetic(
        jax.random.key(int(env_cfg.seed)),
        dim,
        num_arms,
        pool_size=int(env_cfg.pool_size),
        scale=float(env_cfg.scale),
    )
    return env, params, None


@register_env("table")
def _build_table(env_cfg: ConfigDict, dim: int, num_arms: int, cache_dir, horizon):
    del horizon  # phases repeat cyclically
    from mjx_bite.envs.table import build_table

    return build_table(env_cfg, dim, num_arms, cache_dir)


@register_env("live")
def _build_live(env_cfg: ConfigDict, dim: int, num_arms: int, cache_dir, horizon):
    del horizon  # phases repeat cyclically
    from mjx_bite.envs.live import build_live

    return build_live(env_cfg, dim, num_arms, cache_dir)


@register_env("logged")
def _build_logged(env_cfg: ConfigDict, dim: int, num_arms: int, cache_dir, horizon):
    from mjx_bite.envs.table import build_logged

    return build_logged(env_cfg, dim, num_arms, cache_dir, horizon=horizon)


def load_config(config: ConfigDict | str | os.PathLike) -> ConfigDict:
    """A ConfigDict as is, or a config file path ('file.py' or 'file.py:variant')."""
    if isinstance(config, ConfigDict):
        return config
    from mjx_bite.configs_loader import load_config_file

    return load_config_file(str(config))


def validate_sweep(cfg: ConfigDict) -> None:
    """Raises ValueError naming the first bad field, before any compile."""
    for name in cfg.algorithms:
        if name not in bandits.ALGORITHMS:
            raise ValueError(
                f"algorithms: unknown {name!r}; "
                f"choose from {sorted(bandits.ALGORITHMS)}"
            )
    dims = tuple(cfg.axes.get("dim", (cfg.base.dim,)))
    for d in dims:
        if not (isinstance(d, int) and d >= 1):
            raise ValueError(f"dim must be a positive integer, got {d!r}")
    if int(cfg.base.horizon) < 1:
        raise ValueError(f"horizon must be >= 1, got {cfg.base.horizon}")
    if int(cfg.num_seeds) < 1:
        raise ValueError(f"num_seeds must be >= 1, got {cfg.num_seeds}")
    env_name = cfg.base.env.name
    if env_name not in ENV_BUILDERS:
        raise ValueError(
            f"env.name: unknown {env_name!r}; known: {sorted(ENV_BUILDERS)}"
        )
    hp = cfg.base.hparams
    bandits.validate_hyper(hp.alpha, hp.reg, hp.epsilon)
    for name in cfg.algorithms:  # static options (e.g. update_form): no tracing
        for d in dims:
            bandits.make_for_runner(
                name,
                int(cfg.base.num_arms),
                d,
                **_factory_options(name, cfg.base.options),
            )
    for name, values in _hyper_axes(cfg).items():
        bandits.validate_hyper(**{name: np.asarray(values, np.float64)})


def _hyper_axes(cfg: ConfigDict) -> dict[str, tuple]:
    return {k: tuple(v) for k, v in cfg.axes.items() if k != "dim"}


def _factory_options(name: str, options: ConfigDict) -> dict:
    params = inspect.signature(bandits.ALGORITHMS[name][0]).parameters
    return {k: v for k, v in options.items() if k in params}


def execute_sweep(
    cfg: ConfigDict,
    out_dir: str | os.PathLike | None = None,
    cache_dir: str | os.PathLike | None = None,
    progress: bool = True,
) -> pd.DataFrame:
    """Runs a sweep config; writes the output files when out_dir is given.

    Outputs: summary.csv, summary.md, curves.npz, regret_curves.png, config.json,
    provenance.json.

    Returns:
      The summary rows (one per grid point, plus uniform and oracle per d).
    """
    validate_sweep(cfg)
    base = cfg.base
    horizon = int(base.horizon)
    checkpoints = log_checkpoints(horizon, int(cfg.num_checkpoints))
    hyper_default = bandits.Hyper(
        float(base.hparams.alpha), float(base.hparams.reg), float(base.hparams.epsilon)
    )
    dims = tuple(cfg.axes.get("dim", (base.dim,)))
    num_arms = int(base.num_arms)
    cache = cache_root(cache_dir)
    budget = int(cfg.memory_budget_gb * 1024**3) or None
    frames, means, cis = [], [], []
    for dim in dims:
        env, params, prior = ENV_BUILDERS[base.env.name](
            base.env, dim, num_arms, cache, horizon
        )
        if not base.warm_start:
            prior = None
        for name in cfg.algorithms:
            bandit = bandits.make_for_runner(
                name, num_arms, dim, **_factory_options(name, base.options)
            )
            grid = build_grid(name, _hyper_axes(cfg), int(cfg.num_seeds), hyper_default)
            metrics = run_grid(
                bandit,
                env,
                params,
                grid,
                horizon,
                checkpoints=checkpoints,
                prior=prior,
                base_seed=int(cfg.seed),
                chunk_size=int(cfg.chunk_size) or None,
                memory_budget=budget,
                refresh_every=int(base.options.refresh_every),
                refactor=bool(base.options.refactor),
                resume_dir=cache / "sweep_chunks",
                progress=progress,
            )
            df, m, c = summarize_points(
                name, dim, horizon, grid.points, grid.point, metrics
            )
            frames.append(df), means.append(m), cis.append(c)
        keys = learner_keys(
            np.arange(int(cfg.num_seeds), dtype=np.uint32), int(cfg.seed)
        )
        base_metrics = run_baselines(env, params, keys, horizon, checkpoints)
        for name in ("uniform", "oracle"):
            met = jax.tree.map(np.asarray, base_metrics[name])
            df, m, c = summarize_points(
                name, dim, horizon, ({},), np.zeros(int(cfg.num_seeds), np.int32), met
            )
            frames.append(df), means.append(m), cis.append(c)
    summary = pd.concat(frames, ignore_index=True)
    # Across hosts every process holds all results; the first one writes them.
    if out_dir is not None and jax.process_index() == 0:
        _write_outputs(
            pathlib.Path(out_dir),
            cfg,
            summary,
            np.asarray(checkpoints),
            np.concatenate(means),
            np.concatenate(cis),
        )
    return summary


def run_sweep(config: ConfigDict | str | os.PathLike) -> pd.DataFrame:
    """Runs a sweep (ConfigDict or config file path) and returns summary rows."""
    return execute_sweep(load_config(config), progress=False)


def _write_outputs(out, cfg, summary, checkpoints, means, cis) -> None:
    from mjx_bite.analysis.plots import plot_regret_curves

    out.mkdir(parents=True, exist_ok=True)
    write_provenance(out, cfg)
    labels = [row_label(r) for _, r in summary.iterrows()]
    atomic_write_text(out / "summary.csv", summary.to_csv(index=False))
    atomic_write_text(out / "summary.md", to_markdown(summary))
    atomic_save_npz(
        out / "curves.npz",
        checkpoints=checkpoints,
        regret_mean=means,
        regret_ci95=cis,
        label=np.asarray(labels, dtype=np.str_),
        **{
            col: summary[col].to_numpy()
            for col in ("algorithm", "alpha", "reg", "epsilon", "dim")
        },
    )
    shown = _best_rows(summary, int(cfg.plot_top))
    plot_regret_curves(
        out / "regret_curves.png",
        checkpoints,
        means[shown],
        cis[shown],
        [labels[i] for i in shown],
        title=f"{cfg.base.env.name} bandit, {int(cfg.num_seeds)} seeds, 95% CI",
    )


def _best_rows(summary: pd.DataFrame, top: int) -> list[int]:
    """Row indices: the `top` lowest-regret settings per algorithm and d, baselines."""
    keep = []
    for _, group in summary.groupby(["algorithm", "dim"], sort=False):
        if group["algorithm"].iloc[0] in ("uniform", "oracle"):
            keep.extend(group.index.tolist())
        else:
            keep.extend(group.nsmallest(top, "regret_mean").index.tolist())
    return sorted(keep)
