"""`mjx-bite protocol`: the robot protocol -> DIR/protocol_summary.csv and plots.

Gets the outcome table and the contexts at width d through the simulation's and
perception's cached entry points (`mjx_bite.commands.simulate.load_or_simulate`,
`mjx_bite.perception.pipeline.featurize`), or from flags["outcome_table"] and
flags["contexts"] (a ContextTable) when a caller already holds them. Writes
protocol_summary.csv, protocol_actions.png, protocol_actions.npz (recorded
actions [G, S, T] and optimal flags), with the warm start prior_beliefs.csv
(per phase food and action: the prior's predicted and the true success, LinUCB's
width sqrt(x^T A^-1 x) and the attempts the prior weighs as, 1 / x^T A^-1 x;
see protocol.prior_beliefs), config.json and provenance.json.
"""

from __future__ import annotations

import pathlib

import jax
import numpy as np
import pandas as pd

from mjx_bite import protocol
from mjx_bite.constants import BACKGROUNDS
from mjx_bite.io import atomic_save_npz, atomic_write_text, write_provenance


def typed(config) -> dict:
    """ConfigDict -> typed protocol settings; raises ValueError before compute."""
    phases = protocol.check_phases([(str(f), int(n)) for f, n in config.phases])
    learners = tuple(
        protocol.Learner(str(lr.algorithm), float(lr.alpha), float(lr.epsilon))
        for lr in config.learners
    )
    if not learners:
        raise ValueError("learners: at least one learner setting is needed")
    dim = int(config.dim)
    if "featurizer" in config:
        dims = tuple(int(d) for d in config.featurizer.dims)
        if dim not in dims:
            raise ValueError(
                f"dim={dim} is not a featurizer width; featurizer.dims = {dims}"
            )
    bad = [b for b in config.backgrounds if b not in BACKGROUNDS]
    if bad:
        raise ValueError(f"backgrounds: unknown {bad}; expected {BACKGROUNDS}")
    if int(config.num_seeds) < 1:
        raise ValueError(f"num_seeds must be >= 1, got {config.num_seeds}")
    if int(config.prior_rows_per_instance) < 1:
        raise ValueError("prior_rows_per_instance must be >= 1")
    for lr in learners:
        if lr.algorithm not in protocol.bandits.ALGORITHMS:
            raise ValueError(
                f"learners: unknown algorithm {lr.algorithm!r}; "
                f"choose from {sorted(protocol.bandits.ALGORITHMS)}"
            )
        protocol.bandits.validate_hyper(lr.alpha, float(config.reg), lr.epsilon)
    return dict(
        phases=phases,
        learners=learners,
        dim=dim,
        reg=float(config.reg),
        num_seeds=int(config.num_seeds),
        seed=int(config.seed),
        backgrounds=tuple(str(b) for b in config.backgrounds),
        warm_start=bool(config.warm_start),
        prior_rows=int(config.prior_rows_per_instance),
        memory_budget=int(float(config.memory_budget_gb) * 1024**3) or None,
    )


def outcome_table(config, cache_dir, flags: dict):
    """flags["outcome_table"], or the simulation's cached table for config.sim."""
    if flags.get("outcome_table") is not None:
        return flags["outcome_table"]
    from mjx_bite.commands import simulate

    load = getattr(simulate, "load_or_simulate", None)
    if load is None:
        raise ValueError(
            "protocol needs mjx_bite.commands.simulate.load_or_simulate(sim_config, "
            "cache_dir) -> OutcomeTable, which does not exist yet"
        )
    return load(config.sim, pathlib.Path(cache_dir))


def context_table(config, table, dim: int, cache_dir, flags: dict):
    """flags["contexts"], or perception's cached contexts of width dim."""
    if flags.get("contexts") is not None:
        return flags["contexts"]
    from mjx_bite.commands import featurize as featurize_cmd
    from mjx_bite.perception import pipeline

    # Only width d: the renders and the d-network come from their caches.
    spec = featurize_cmd.spec_from_config(config.featurizer)
    spec = spec._replace(dims=(dim,), alternatives=False)
    pipeline.validate(spec, table)
    return pipeline.featurize(table, spec, pathlib.Path(cache_dir)).contexts[dim]


def protocol_inputs(table, ctx, phases, backgrounds) -> tuple:
    """(TableParams, seen [N], allowed [N]) from an OutcomeTable and a ContextTable.

    allowed marks the instances on the schedule's backgrounds.
    """
    n = table.success.shape[0]
    instance = np.asarray(ctx.instance)
    if np.sort(instance).tolist() != list(range(n)):
        raise ValueError(
            f"contexts cover instances {instance.size} rows, not each of the "
            f"table's {n} instances once"
        )
    order = np.argsort(instance)
    features = np.asarray(ctx.features, np.float32)[order]
    seen = np.asarray(ctx.seen, bool)[order]
    allowed = np.isin(np.asarray(ctx.background)[order], backgrounds)
    params = protocol.protocol_params(
        features,
        table.success,
        table.valid,
        table.food,
        table.food_names,
        phases,
        allowed,
    )
    return params, seen, allowed


def run(config, out_dir: pathlib.Path, cache_dir, flags: dict) -> None:
    """Runs the protocol (see the module docstring for the outputs)."""
    s = typed(config)
    cache_dir = pathlib.Path(cache_dir) if cache_dir is not None else None
    table = outcome_table(config, cache_dir, flags)
    unknown = [f for f, _ in s["phases"] if f not in table.food_names]
    if unknown:
        raise ValueError(
            f"phases name food(s) {unknown} the outcome table lacks; "
            f"it has {list(table.food_names)}"
        )
    ctx = context_table(config, table, s["dim"], cache_dir, flags)
    if ctx.features.shape[1] != s["dim"]:
        raise ValueError(f"contexts have d={ctx.features.shape[1]}, not {s['dim']}")
    params, seen, allowed = protocol_inputs(table, ctx, s["phases"], s["backgrounds"])
    key = jax.random.key(s["seed"])
    prior = None
    if s["warm_start"]:
        prior = protocol.warm_start_prior(
            jax.random.fold_in(key, 1), params, seen, s["prior_rows"]
        )
    record = protocol.run_protocol(
        params,
        s["dim"],
        s["learners"],
        s["reg"],
        s["num_seeds"],
        prior=prior,
        base_seed=s["seed"],
        memory_budget=s["memory_budget"],
    )
    rows = protocol.summary_rows(record, s["learners"], s["reg"], s["dim"], s["phases"])
    summary = pd.DataFrame(rows, columns=list(protocol.SUMMARY_COLUMNS))
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_provenance(out_dir, config)
    if prior is not None:
        beliefs = pd.DataFrame(
            protocol.prior_beliefs(
                prior,
                params,
                s["reg"],
                table.food,
                table.food_names,
                [f for f, _ in s["phases"]],
                allowed,
            ),
            columns=list(protocol.BELIEF_COLUMNS),
        )
        atomic_write_text(
            out_dir / "prior_beliefs.csv",
            beliefs.to_csv(index=False, float_format="%.4g"),
        )
        print(beliefs.round(3).to_string(index=False))
    atomic_write_text(out_dir / "protocol_summary.csv", summary.to_csv(index=False))
    labels = [protocol.learner_label(lr) for lr in s["learners"]]
    atomic_save_npz(
        out_dir / "protocol_actions.npz",
        actions=record.actions,
        optimal=record.optimal,
        label=np.asarray(labels, np.str_),
    )
    protocol.plot_action_counts(
        out_dir / "protocol_actions.png", record.actions, labels, s["phases"]
    )
    print(summary.to_string(index=False))
    print(f"wrote {out_dir}/protocol_summary.csv, protocol_actions.png/.npz")
