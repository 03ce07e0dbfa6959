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
    from mjx_bite.envs.synthetic import make_synthetic

    env, params = make_synthetic(jax.random.key(1), 8, pool_size=64)
    out = {"devices": len(jax.devices())}
    rows = np.random.default_rng(0).normal(size=(6, 30, 9)).astype(np.float32)
    prior = bandits.Prior(np.einsum("kni,knj->kij", rows, rows), rows.mean(axis=1))
    for name in ("linucb", "egreedy", "warm linucb"):
        algorithm = name.split()[-1]
        bandit = bandits.make(algorithm, 6, 8)
        grid = build_grid(algorithm, dict(alpha=(0.0, 0.5), epsilon=(0.0, 0.3)), 5)
        kw = dict(checkpoints=log_checkpoints(100, 8), progress=False)
        if name.startswith("warm"):  # chunks share their initial states
            kw["prior"] = prior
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
    for name in ("linucb", "egreedy", "warm linucb"):
        assert result[name]["same_actions"], result
        assert result[name]["max_regret_diff"] < 1e-4, result


SIM_SCRIPT = textwrap.dedent(
    """
    import json
    import jax
    import jax.numpy as jnp
    import numpy as np
    from configs import foods as foods_config
    from mjx_bite import outcomes, sim
    from mjx_bite.sim import skewer

    def attempt(key, inst, action):  # a cheap deterministic stand-in for physics
        u = jax.random.uniform(key, ())
        return skewer.Outcome(
            success=(u < inst.tine.shaft_shear / 5e3) & (action % 2 == 1),
            valid=u > 0.05, peak_axial_force=u, embedded_depth=inst.half_size[2],
            insertion_slip=jnp.zeros(()), haptic=jnp.full((skewer.NUM_HAPTIC, 6), u),
            final_height=jnp.zeros(()), lateral_slip=jnp.zeros(()),
        )

    library = sim.make_library(foods_config.FOODS)
    spec = outcomes.TableSpec(scene=sim.SceneSpec(), foods=("apple", "carrot"),
                              num_instances=2, num_seeds=3, seed=0)
    inst, names = outcomes.table_instances(spec, library)
    runner = outcomes.make_runner(attempt)
    key = jax.random.key(0)
    one = outcomes.simulate(key, runner, inst, names, 3, 10, devices=jax.devices()[:1])
    many = outcomes.simulate(key, runner, inst, names, 3, 10)
    print(json.dumps({
        "devices": len(jax.devices()),
        "same": bool(np.array_equal(one.success, many.success)
                     and np.array_equal(one.valid, many.valid)
                     and np.allclose(one.haptic, many.haptic)),
    }))
    """
)


def test_sharded_simulation_batches_match_single_device():
    env = dict(
        os.environ,
        XLA_FLAGS="--xla_force_host_platform_device_count=4",
        JAX_PLATFORMS="cpu",
    )
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.run(
        [sys.executable, "-c", SIM_SCRIPT],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
        cwd=root,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result == {"devices": 4, "same": True}
