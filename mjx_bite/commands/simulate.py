"""`mjx-bite simulate`: outcome table (cached) and DIR/skewer_outcomes.csv."""

from __future__ import annotations

import logging
import pathlib

import jax
import numpy as np
from ml_collections import ConfigDict

from mjx_bite import inputs, outcomes, specs
from mjx_bite.io import write_provenance

log = logging.getLogger(__name__)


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
        scn, params, sim.take(inst, 0), jax.random.key(seed + 1), table.names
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


def run(
    config: ConfigDict, out_dir: pathlib.Path | None, cache_dir, gif: bool = False
) -> None:
    """Simulates the configured table; writes the CSV, the table and provenance.

    out_dir None: compute (and cache) only, write no output (a process other than
    the first under --distributed).
    """
    sim = specs.sim_spec(config)
    spec, library, params = sim.table, sim.library, sim.params
    if out_dir is not None:
        out_dir = pathlib.Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        write_provenance(out_dir, config)
    table, digest, hit = inputs.outcome_table(sim, cache_dir)
    if out_dir is None:
        return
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
    if gif:
        food = "banana_ripe" if "banana_ripe" in spec.foods else spec.foods[0]
        path = write_gif(out_dir / "skewer.gif", spec, library, params, food)
        print(f"wrote {path}")
