"""`mjx-bite protocol`: the robot protocol -> DIR/protocol_summary.csv and plots.

Gets the outcome table and the contexts at width d through the simulation's and
perception's caches (`mjx_bite.inputs`), or takes them as arguments when a
caller already holds them. Writes
protocol_summary.csv, protocol_actions.png, protocol_actions.npz (recorded
actions [G, S, T] and optimal flags), with the warm start prior_beliefs.csv
(per phase food and action: the prior's predicted and the true success, LinUCB's
width sqrt(x^T A^-1 x) and the attempts the prior weighs as, 1 / x^T A^-1 x;
see protocol.prior_beliefs), config.json and provenance.json; with a
`frontier` block, protocol_frontier.csv and .png (mjx_bite.frontier: every prior
form x strength x learner, 95% CIs, which settings meet the robot's figures).
"""

from __future__ import annotations

import pathlib

import jax
import numpy as np
import pandas as pd

from mjx_bite import bandits, frontier, inputs, protocol, specs
from mjx_bite.analysis.plots import plot_action_counts, plot_frontier
from mjx_bite.envs.table import warm_start_prior
from mjx_bite.io import atomic_save_npz, atomic_write_text, write_provenance


def run(config, out_dir: pathlib.Path, cache_dir, table=None, contexts=None) -> None:
    """Runs the protocol (see the module docstring for the outputs).

    table, contexts: the OutcomeTable and the ContextTable of width d when the
    caller holds them (default: through the simulation's and perception's
    caches). out_dir None: compute only, write no output.
    """
    s = specs.protocol_spec(config)
    cache_dir = pathlib.Path(cache_dir) if cache_dir is not None else None
    if table is None:
        table = inputs.load_or_simulate(s.sim, cache_dir)
    unknown = [f for f, _ in s.phases if f not in table.food_names]
    if unknown:
        raise ValueError(
            f"phases name food(s) {unknown} the outcome table lacks; "
            f"it has {list(table.food_names)}"
        )
    ctx = contexts
    if ctx is None:
        ctx = inputs.context_table(s.featurizer, table, s.dim, cache_dir)
    if ctx.features.shape[1] != s.dim:
        raise ValueError(f"contexts have d={ctx.features.shape[1]}, not {s.dim}")
    params, seen, allowed = protocol.protocol_inputs(
        table, ctx, s.phases, s.backgrounds
    )
    key = jax.random.key(s.seed)
    prior = None
    if s.prior_form != "none":
        prior = warm_start_prior(
            jax.random.fold_in(key, 1),
            params,
            seen,
            s.prior_rows,
            form=s.prior_form,
            food=np.asarray(table.food),
        )
    record = protocol.run_protocol(
        params,
        s.dim,
        s.learners,
        s.reg,
        s.num_seeds,
        prior=prior,
        base_seed=s.seed,
        memory_budget=s.memory_budget,
        sampling=s.sampling,
    )
    if out_dir is None:  # a process other than the first under --distributed
        return
    rows = protocol.summary_rows(record, s.learners, s.reg, s.dim, s.phases)
    summary = pd.DataFrame(rows, columns=list(protocol.SUMMARY_COLUMNS))
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_provenance(out_dir, config)
    if prior is not None:
        beliefs = pd.DataFrame(
            protocol.prior_beliefs(
                # as the learners start: weighed as prior.strength attempts per arm
                bandits.scaled_prior(prior, s.prior_strength),
                params,
                s.reg,
                table.food,
                table.food_names,
                [f for f, _ in s.phases],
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
    labels = [protocol.learner_label(lr) for lr in s.learners]
    atomic_save_npz(
        out_dir / "protocol_actions.npz",
        actions=record.actions,
        optimal=record.optimal,
        label=np.asarray(labels, np.str_),
    )
    plot_action_counts(
        out_dir / "protocol_actions.png", record.actions, labels, s.phases
    )
    print(summary.to_string(index=False))
    print(f"wrote {out_dir}/protocol_summary.csv, protocol_actions.png/.npz")
    if s.frontier is not None:
        _write_frontier(s, params, seen, table, key, out_dir)


def _write_frontier(s, params, seen, table, key, out_dir: pathlib.Path) -> None:
    """DIR/protocol_frontier.csv and .png: every form x strength x learner."""
    rows = frontier.run_frontier(
        s.frontier,
        params,
        seen,
        np.asarray(table.food),
        jax.random.fold_in(key, 1),  # the same logged attempts as the warm start
        dim=s.dim,
        reg=s.reg,
        phases=s.phases,
        prior_rows=s.prior_rows,
        base_seed=s.seed,
        memory_budget=s.memory_budget,
        sampling=s.sampling,
    )
    table_rows = pd.DataFrame(rows, columns=list(frontier.FRONTIER_COLUMNS))
    atomic_write_text(out_dir / "protocol_frontier.csv", table_rows.to_csv(index=False))
    plot_frontier(out_dir / "protocol_frontier.png", table_rows, frontier.TARGETS)
    met = table_rows[table_rows.meets_targets]
    print(f"frontier: {len(met)} of {len(table_rows)} settings meet all three targets")
    print(f"wrote {out_dir}/protocol_frontier.csv, protocol_frontier.png")
