"""The cached inputs of the environments: a sim spec's OutcomeTable and its contexts.

Each stage runs once and is cached (outcomes.build_table, perception.pipeline);
these entry points take typed specs (mjx_bite.specs builds them from configs)
and return the cached value, computing it on a miss.
"""

from __future__ import annotations

import pathlib
from typing import Any, NamedTuple


class SimSpec(NamedTuple):
    """Everything that determines a simulated OutcomeTable."""

    table: Any  # outcomes.TableSpec: scene, foods, backgrounds, counts, seed
    library: dict  # food name -> sim.FoodSpec
    params: Any  # sim.skewer.SimParams: per-rollout physics (backgrounds, noise)
    chunk_size: int  # rollouts per device call (does not change results)


def tqdm_factory(desc: str):
    """progress_factory for outcomes.build_table: one tqdm bar over chunks."""
    from tqdm.auto import tqdm

    def make(total: int):
        bar = tqdm(total=total, desc=desc, unit="chunk")

        def update(done: int) -> None:
            bar.update(done - bar.n)
            if done >= total:
                bar.close()

        return update

    return make


def outcome_table(sim: SimSpec, cache_dir, progress: bool = True):
    """The OutcomeTable of a sim spec: from the cache, or simulated (and cached).

    Returns:
      (OutcomeTable, cache key, cache hit).
    """
    from mjx_bite import outcomes

    return outcomes.build_table(
        sim.table,
        sim.library,
        sim.params,
        sim.chunk_size,
        cache_dir=None if cache_dir is None else pathlib.Path(cache_dir),
        progress_factory=(
            tqdm_factory(f"simulate ({sim.table.scene.mode})") if progress else None
        ),
    )


def load_or_simulate(sim: SimSpec, cache_dir):
    """The OutcomeTable of a sim spec (outcome_table without its key)."""
    return outcome_table(sim, cache_dir)[0]


def check_dims(dims, widths, where: str) -> None:
    """Every d of dims is a featurizer width (a trained network exists for it).

    Args:
      dims: the widths d asked for.
      widths: the featurizer's dims.
      where: the config field that asks, for the message (e.g. "protocol").
    """
    widths = tuple(int(w) for w in widths)
    for d in dims:
        if d not in widths:
            raise ValueError(
                f"{where}: dim={d} is not a featurizer width; featurizer.dims={widths}"
            )


def context_table(featurizer, table, dim: int, cache_dir):
    """Perception's cached contexts of width dim (a ContextTable) for the table.

    Args:
      featurizer: perception.pipeline.FeaturizerSpec.
      table: the OutcomeTable.
      dim: d, one of featurizer.dims.
      cache_dir: cache root.
    """
    from mjx_bite.perception import pipeline

    # Only width d: the renders and the d-network come from their caches.
    spec = featurizer._replace(dims=(dim,), alternatives=False)
    pipeline.validate(spec, table)
    cache = None if cache_dir is None else pathlib.Path(cache_dir)
    return pipeline.featurize(table, spec, cache).contexts[dim]
