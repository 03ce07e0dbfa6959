"""Python API above the core: a sweep config -> environment -> engine -> tables.

This is where a ConfigDict becomes typed values; the engine (sweep.py) never sees one.
"""

from __future__ import annotations

import functools
import os
import pathlib

import jax
import numpy as np
import pandas as pd
from ml_collections import ConfigDict

from mjx_bite import bandits, envs, specs
from mjx_bite.analysis.tables import row_label, summarize_points, to_markdown
from mjx_bite.io import atomic_save_npz, atomic_write_text, cache_root, write_provenance
from mjx_bite.learner_rows import StartCache
from mjx_bite.run import log_checkpoints, run_baselines
from mjx_bite.sweep import build_grid, learner_keys, run_grid


def load_config(config: ConfigDict | str | os.PathLike) -> ConfigDict:
    """A ConfigDict as is, or a config file path ('file.py' or 'file.py:variant')."""
    if isinstance(config, ConfigDict):
        return config
    from mjx_bite.configs_loader import load_config_file

    return load_config_file(str(config))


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
    spec = specs.sweep_spec(cfg)
    horizon = spec.horizon
    checkpoints = log_checkpoints(horizon, spec.num_checkpoints)
    num_arms = spec.num_arms
    cache = cache_root(cache_dir)
    frames, means, cis = [], [], []
    for dim in spec.dims:
        env, params, prior = envs.make(
            spec.env_name,
            spec.env,
            dim,
            num_arms=num_arms,
            cache_dir=cache,
            horizon=horizon,
            prior_form=spec.prior_form,
        )
        # What every algorithm's grid at this d runs with: one start cache, as
        # the algorithms' warm-started inits may be one program (the pooled
        # LinUCB's and epsilon-greedy's), whose factorisations then run once.
        run_at_dim = functools.partial(
            run_grid,
            env=env,
            env_params=params,
            horizon=horizon,
            prior=prior,
            checkpoints=checkpoints,
            refresh_every=int(spec.options["refresh_every"]),
            refactor=bool(spec.options["refactor"]),
            base_seed=spec.seed,
            chunk_size=spec.chunk_size,
            memory_budget=spec.memory_budget,
            resume_dir=cache / "sweep_chunks",
            progress=progress,
            start_cache=StartCache(),
        )
        for name in spec.algorithms:
            bandit = bandits.make_for_runner(
                name, num_arms, dim, gammas=specs.gammas_of(spec),
                **specs.factory_options(name, spec.options),
            )  # fmt: skip
            grid = build_grid(name, spec.axes, spec.num_seeds, spec.hyper)
            metrics = run_at_dim(bandit, grid=grid)
            df, m, c = summarize_points(
                name, dim, horizon, grid.points, grid.point, metrics
            )
            frames.append(df), means.append(m), cis.append(c)
        keys = learner_keys(np.arange(spec.num_seeds, dtype=np.uint32), spec.seed)
        base_metrics = run_baselines(env, params, keys, horizon, checkpoints)
        for name in ("uniform", "oracle"):
            met = jax.tree.map(np.asarray, base_metrics[name])
            df, m, c = summarize_points(
                name, dim, horizon, ({},), np.zeros(spec.num_seeds, np.int32), met
            )
            frames.append(df), means.append(m), cis.append(c)
    summary = pd.concat(frames, ignore_index=True)
    # Across hosts every process holds all results; the first one writes them.
    if out_dir is not None and jax.process_index() == 0:
        _write_outputs(
            pathlib.Path(out_dir),
            cfg,
            spec,
            summary,
            np.asarray(checkpoints),
            np.concatenate(means),
            np.concatenate(cis),
        )
    return summary


def run_sweep(config: ConfigDict | str | os.PathLike) -> pd.DataFrame:
    """Runs a sweep (ConfigDict or config file path) and returns summary rows."""
    return execute_sweep(load_config(config), progress=False)


def _write_outputs(out, cfg, spec, summary, checkpoints, means, cis) -> None:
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
            for col in ("algorithm", "alpha", "reg", "epsilon", "gamma", "dim")
        },
    )
    shown = _best_rows(summary, spec.plot_top)
    plot_regret_curves(
        out / "regret_curves.png",
        checkpoints,
        means[shown],
        cis[shown],
        [labels[i] for i in shown],
        title=f"{spec.env_name} bandit, {spec.num_seeds} seeds, 95% CI",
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
