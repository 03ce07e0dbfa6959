"""`mjx-bite simulate`: outcome table (cached) and DIR/skewer_outcomes.csv."""

from __future__ import annotations

import logging
import pathlib

import jax
import numpy as np
from ml_collections import ConfigDict

from mjx_bite import outcomes
from mjx_bite.io import write_provenance

log = logging.getLogger(__name__)


def typed(config: ConfigDict):
    """ConfigDict -> (TableSpec, library, SimParams, chunk_size)."""
    from mjx_bite import sim
    from mjx_bite.sim import scene as scene_lib
    from mjx_bite.sim import skewer

    if config.mode not in sim.FORK_MODES:
        raise ValueError(f"mode must be one of {sim.FORK_MODES}, got {config.mode!r}")
    if int(config.chunk_size) < 1:
        raise ValueError("chunk_size must be >= 1")
    library = sim.make_library(config.library.to_dict())
    spec = outcomes.TableSpec(
        scene=sim.SceneSpec(
            mode=config.mode,
            dt=float(config.dt),
            iterations=int(config.iterations),
            ls_iterations=int(config.ls_iterations),
        ),
        foods=tuple(config.foods),
        backgrounds=tuple(config.backgrounds),
        num_instances=int(config.num_instances),
        num_seeds=int(config.num_seeds),
        seed=int(config.seed),
        split_shapes=bool(config.get("split_shapes", False)),
    )
    params = skewer.SimParams(
        backgrounds=scene_lib.background_arrays(background_physics(config)),
        tip_resistance=skewer.check_tip_resistance(
            config.get("tip_resistance", "axial")
        ),
        controller=sim.controller_from_config(config),
    )
    return spec, library, params, int(config.chunk_size)


def background_physics(config: ConfigDict) -> dict:
    """The config's per-background contact physics (library default if absent)."""
    from mjx_bite.sim import scene as scene_lib

    entries = config.get("background_physics")
    if entries is None:
        return scene_lib.DEFAULT_BACKGROUNDS
    return scene_lib.make_backgrounds(entries.to_dict())


def load_or_simulate(config: ConfigDict, cache_dir) -> outcomes.OutcomeTable:
    """The OutcomeTable of a sim config: from the cache, or simulated (and cached)."""
    spec, library, params, chunk = typed(config)
    cache = None if cache_dir is None else pathlib.Path(cache_dir)
    table, _, _ = outcomes.build_table(
        spec,
        library,
        params,
        chunk,
        cache_dir=cache,
        progress_factory=_tqdm_factory(f"simulate ({spec.scene.mode})"),
    )
    return table


def _tqdm_factory(desc: str):
    from tqdm.auto import tqdm

    def make(total: int):
        bar = tqdm(total=total, desc=desc, unit="chunk")

        def update(done: int) -> None:
            bar.update(done - bar.n)
            if done >= total:
                bar.close()

        return update

    return make


def write_gif(path: pathlib.Path, spec, library, params, food: str, seed: int = 0):
    """Animation of one attempt per action on one instance of `food` (isolated)."""
    import imageio.v3 as iio

    from mjx_bite import sim
    from mjx_bite.io import atomic_write_bytes
    from mjx_bite.sim import render, skewer

    table = sim.food_table(library)
    inst = sim.sample_instances(
        jax.random.key(seed), table, np.array([table.names.index(food)]), np.array([0])
    )
    scn = sim.make_scene(spec.scene)
    out, trace = skewer.trace_actions(
        scn, params, sim.take(inst, 0), jax.random.key(seed + 1)
    )
    traces = [jax.tree.map(lambda x, a=a: x[a], trace) for a in range(6)]
    titles = [
        f"{food} {name}: {'ok' if out.success[a] else 'fail'}"
        for a, name in enumerate(sim.ACTION_NAMES)
    ]
    frames = render.animation_frames(scn.mj_model, traces, titles, stride=2)
    data = iio.imwrite(
        "<bytes>", np.stack(frames), extension=".gif", duration=60, loop=0
    )
    return atomic_write_bytes(path, data)


def run(config: ConfigDict, out_dir: pathlib.Path, cache_dir, flags: dict) -> None:
    """Simulates the configured table; writes the CSV, the table and provenance."""
    spec, library, params, chunk = typed(config)
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_provenance(out_dir, config)
    table, digest, hit = outcomes.build_table(
        spec,
        library,
        params,
        chunk,
        cache_dir=pathlib.Path(cache_dir),
        progress_factory=_tqdm_factory(f"simulate ({spec.scene.mode})"),
    )
    outcomes.write_csv(out_dir / "skewer_outcomes.csv", table)
    outcomes.save_table(out_dir / "outcome_table.npz", table)
    num_nan = int((~table.valid).sum())
    rate = outcomes.success_rate(table)
    message = (
        f"outcome table {digest} ({'cache hit' if hit else 'simulated'}): "
        f"{table.success.shape[0]} instances x 6 actions x {table.success.shape[2]} "
        f"seeds; {num_nan} NaN rollouts left out of trials; "
        f"pooled success {np.nanmean(rate):.3f}"
    )
    log.info(message)
    print(message)
    print(f"wrote {out_dir}/skewer_outcomes.csv and outcome_table.npz")
    if flags.get("gif"):
        food = "banana_ripe" if "banana_ripe" in spec.foods else spec.foods[0]
        path = write_gif(out_dir / "skewer.gif", spec, library, params, food)
        print(f"wrote {path}")
