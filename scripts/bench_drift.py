"""Regret after a switch of the best arm: LinUCB against discounted LinUCB.

A linear-Gaussian bandit whose arms change at T/2: loss of arm a at context x is
mu_a + theta_a . x + sigma * noise, with (mu, theta) of phase 1 before T/2 and of
phase 2 after; arm 0 is best in phase 1 and worst in phase 2, arm 1 the reverse.
Contexts, noise and the phase parameters come from explicit keys; every learner
setting sees the same S streams (seed s: the same key), so differences are
paired. Each algorithm runs as one jit(vmap) over settings x seeds.

    PYTHONPATH=. python scripts/bench_drift.py --out results/bench
"""

from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite import bandits
from mjx_bite import run as runner
from mjx_bite.analysis.tables import ci95

K = 6


def make_switch_env(key: jax.Array, dim: int, horizon: int, sigma: float):
    """(Env, params): the two-phase linear-Gaussian bandit described above."""
    key_theta, key_mu = jax.random.split(key)
    theta = 0.1 * jax.random.normal(key_theta, (2, K, dim)) / np.sqrt(dim)
    mu = 0.5 + 0.05 * jax.random.uniform(key_mu, (2, K))  # others: ~0.5
    mu = mu.at[0, 0].set(0.2).at[0, 1].set(0.6)  # phase 1: arm 0 best
    mu = mu.at[1, 0].set(0.8).at[1, 1].set(0.2)  # phase 2: arm 1 best, arm 0 worst
    params = dict(theta=theta, mu=mu)
    switch = horizon // 2

    def reset(key, params):
        del key, params

    def observe(key, params, state, t):
        del state
        x = jax.random.normal(key, (dim,), jnp.float32)
        phase = (t >= switch).astype(jnp.int32)
        mean = params["mu"][phase] + params["theta"][phase] @ x
        return runner.Round(x, mean.astype(jnp.float32), None)

    def loss(key, params, state, rnd, action):
        del params, state
        return rnd.mean_loss[action] + sigma * jax.random.normal(key, ())

    return runner.Env(K, dim, reset, observe, loss), params


def run_settings(name, env, params, horizon, settings, seeds):
    """Metrics [G * S] of one algorithm's settings (alpha, reg, eps, gamma) x seeds."""
    bandit = bandits.make_for_runner(name, K, env.dim)
    run = runner.make_run(bandit, env, horizon, checkpoints=(horizon // 2, horizon))
    table = np.repeat(np.asarray(settings, np.float32), seeds, axis=0)
    hp = bandits.broadcast_hyper(
        bandits.Hyper(*(jnp.asarray(c) for c in table.T)), table.shape[0]
    )
    keys = jax.vmap(jax.random.key)(jnp.tile(jnp.arange(seeds, dtype=jnp.uint32),
                                             len(settings)))  # fmt: skip
    fn = jax.jit(jax.vmap(run, in_axes=(None, 0, 0, None)))
    start = time.perf_counter()
    out = jax.block_until_ready(fn(params, hp, keys, None))
    return np.asarray(out.regret).reshape(len(settings), seeds, 2), (
        time.perf_counter() - start
    )


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--dim", type=int, default=8)
    p.add_argument("--horizon", type=int, default=2000)
    p.add_argument("--seeds", type=int, default=256)
    p.add_argument("--alpha", type=float, default=0.1)
    p.add_argument("--reg", type=float, default=1.0)
    p.add_argument("--sigma", type=float, default=0.3)
    p.add_argument("--gammas", default="0.95,0.98,0.99")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("."))
    args = p.parse_args(argv)
    gammas = [float(g) for g in args.gammas.split(",") if g]
    bandits.validate_hyper(args.alpha, args.reg, 0.0, np.asarray(gammas))
    if args.horizon < 4 or args.seeds < 2 or args.dim < 1:
        p.error("horizon >= 4, seeds >= 2 and dim >= 1 are needed")
    env, params = make_switch_env(jax.random.key(0), args.dim, args.horizon,
                                  args.sigma)  # fmt: skip
    base = (args.alpha, args.reg, 0.0)
    lin, lin_s = run_settings("linucb", env, params, args.horizon, [(*base, 1.0)],
                              args.seeds)  # fmt: skip
    dis, dis_s = run_settings("dlinucb", env, params, args.horizon,
                              [(*base, g) for g in gammas], args.seeds)  # fmt: skip
    after = lambda r: r[..., 1] - r[..., 0]  # noqa: E731 regret in rounds T/2..T
    lin_after = after(lin[0])
    lines = [
        "# Regret after a switch of the best arm (LinUCB vs D-LinUCB)",
        "",
        f"- host CPU: {os.cpu_count()} cores, jax {jax.__version__} "
        f"({jax.devices()[0].device_kind}); load average at start "
        f"{os.getloadavg()[0]:.1f}; `scripts/bench_drift.py {' '.join(argv)}`",
        f"- K = {K}, d = {args.dim}, T = {args.horizon} (switch at T/2), "
        f"{args.seeds} seeds (paired streams), alpha = {args.alpha}, "
        f"reg = {args.reg}, noise sd {args.sigma}; wall s: linucb {lin_s:.1f}, "
        f"dlinucb {dis_s:.1f} (compile included)",
        "- regret: cumulative pseudo-regret; 95% CI = 1.96 sd / sqrt(S); the "
        "difference is paired (LinUCB minus D-LinUCB, per seed)",
        "",
        "| algorithm | gamma | regret after switch | 95% CI | regret before | "
        "LinUCB minus this (after) | 95% CI | beats LinUCB by > CI |",
        "|---|---:|---:|---:|---:|---:|---:|---|",
        f"| linucb | | {lin_after.mean():.1f} | {ci95(lin_after):.1f} | "
        f"{lin[0, :, 0].mean():.1f} | | | |",
    ]
    for g, reg in zip(gammas, dis, strict=True):
        diff = lin_after - after(reg)
        beats = diff.mean() > ci95(diff) and (
            lin_after.mean() - ci95(lin_after) > after(reg).mean() + ci95(after(reg))
        )
        lines.append(
            f"| dlinucb | {g:g} | {after(reg).mean():.1f} | {ci95(after(reg)):.1f} | "
            f"{reg[:, 0].mean():.1f} | {diff.mean():.1f} | {ci95(diff):.1f} | "
            f"{'yes' if beats else 'no'} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=args.out, delete=False) as tmp:
        tmp.write(text)
    os.replace(tmp.name, args.out / "bench_drift.md")
    print(f"wrote {args.out / 'bench_drift.md'}")


if __name__ == "__main__":
    main(sys.argv[1:])
