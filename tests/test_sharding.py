"""Sharded sweeps on 4 forced host devices equal single-device sweeps."""

import json
import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import json
    import jax
    import numpy as np
    from mjx_bite import bandits
    from mjx_bite.run import log_checkpoints
    from mjx_bite.sweep import build_grid, run_grid
    from mjx_bite.synthetic import make_synthetic

    env, params = make_synthetic(jax.random.key(1), 8, pool_size=64)
    out = {"devices": len(jax.devices())}
    for name in ("linucb", "egreedy"):
        bandit = bandits.make(name, 6, 8)
        grid = build_grid(name, dict(alpha=(0.0, 0.5), epsilon=(0.0, 0.3)), 5)
        kw = dict(checkpoints=log_checkpoints(100, 8), progress=False)
        one = run_grid(bandit, env, params, grid, 100, devices=jax.devices()[:1], **kw)
        many = run_grid(bandit, env, params, grid, 100, chunk_size=6, **kw)
        out[name] = {
            "same_actions": bool(np.array_equal(one.action_counts, many.action_counts)),
            "max_regret_diff": float(np.abs(one.regret - many.regret).max()),
        }
    print(json.dumps(out))
    """
)


def test_sharded_sweep_matches_single_device():
    env = dict(
        os.environ,
        XLA_FLAGS="--xla_force_host_platform_device_count=4",
        JAX_PLATFORMS="cpu",
    )
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["devices"] == 4
    for name in ("linucb", "egreedy"):
        assert result[name]["same_actions"], result
        assert result[name]["max_regret_diff"] < 1e-4, result
