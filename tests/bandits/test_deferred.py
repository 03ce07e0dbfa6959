"""LinUCB's deferred write-back: exact bulk flush, applied in place."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import bandits, memory
from mjx_bite import run as runner
from mjx_bite.bandits import deferred
from mjx_bite.envs.synthetic import make_synthetic

K = 6


def _pending(num_arms, slots, width, used, seed=0):
    rng = np.random.default_rng(seed)
    a_inv = rng.normal(size=(num_arms, width, width)).astype(np.float32)
    pending = deferred.empty(slots, width)
    for _ in range(used):
        u = jnp.asarray(rng.normal(size=width), jnp.float32)
        x = jnp.asarray(rng.normal(size=width), jnp.float32)
        arm = jnp.int32(rng.integers(num_arms))
        pending = deferred.push(pending, u, x, arm, jnp.float32(0.5))
    return a_inv, pending


@pytest.mark.parametrize("used", [0, 5, 16])
def test_flush_applies_every_correction_to_its_arm(jit, used):
    """a_inv[a] - sum_{j: arm_j = a} s_j u_j u_j^T against float64 NumPy; the
    buffer comes back empty."""
    a_inv, pending = _pending(K, 16, 9, used)
    flushed, empty = jit(deferred.flush)(jnp.asarray(a_inv), pending)
    want = a_inv.astype(np.float64)
    u, s, arm = (np.asarray(v, np.float64) for v in pending[:3])
    for j in range(used):
        want[int(arm[j])] -= s[j] * np.outer(u[j], u[j])
    np.testing.assert_allclose(flushed, want, rtol=1e-5, atol=1e-5)
    assert int(empty.count) == 0 and not np.any(np.asarray(empty.scale))


def _learner_state(bandit, num):
    hyper = bandits.broadcast_hyper(bandits.Hyper(alpha=1.0, reg=1.0, epsilon=1.0), num)
    states = jax.eval_shape(jax.vmap(lambda hp: bandit.init(hp)), hyper)
    return states, jax.eval_shape(lambda: hyper)


def test_refresh_temporary_is_a_fraction_of_the_state():
    """At d = 512 the compiled refresh of 4 learners (state donated) needs at
    most 0.25x their state in temporaries: one arm's correction (1/K), not a
    second copy of every inverse. Memory analysis of the CPU program, from
    shapes alone."""
    bandit = bandits.make_for_runner("linucb", K, 512, update_form="deferred")
    num = 4
    states, hyper = _learner_state(bandit, num)
    compiled = (
        jax.jit(jax.vmap(bandit.refresh), donate_argnums=0)
        .lower(states, hyper)
        .compile()
    )
    stats = compiled.memory_analysis()
    state = memory.state_bytes(bandit) * num
    assert stats.temp_size_in_bytes <= 0.25 * state
    assert stats.alias_size_in_bytes >= 0.99 * state  # updated where it lies


def test_chunk_at_full_width_fits_an_80_gb_card():
    """d = 2048, L = 256 deferred learners over 64 rounds, as a sweep compiles
    them: the compiled peak (CPU memory analysis) is within 1.25x their 25.8 GB
    of state."""
    bandit = bandits.make_for_runner("linucb", K, 2048)
    assert dict(bandit.options)["update_form"] == "deferred"
    env, params = make_synthetic(jax.random.key(0), 2048, K, pool_size=64)
    run = runner.make_run(bandit, env, 64, checkpoints=(64,))
    num = 256
    fields = len(bandits.Hyper._fields)
    hyper = bandits.Hyper(*(jax.ShapeDtypeStruct((num,), jnp.float32),) * fields)
    keys = jax.eval_shape(lambda: jax.random.split(jax.random.key(0), num))
    compiled = jax.jit(jax.vmap(run, in_axes=(None, 0, 0))).lower(params, hyper, keys)
    peak = memory.compiled_peak_bytes(compiled.compile())
    state = memory.state_bytes(bandit) * num
    assert 25.7e9 < state < 25.9e9
    assert peak <= 1.25 * state
