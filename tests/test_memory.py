"""Chunk sizing from compiled programs' memory analysis."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_bite import bandits, memory, sweep
from mjx_bite import run as runner
from mjx_bite.envs.synthetic import make_synthetic

K, DIM, HORIZON = 6, 512, 32


@pytest.mark.parametrize("fixed", [0, 10_000, 3_000_000])
@pytest.mark.parametrize("step", [1, 4])
def test_largest_fitting_batch_of_an_affine_peak(fixed, step):
    """peak(n) = fixed + 1000 n: the answer is the largest multiple of `step` at
    or under the budget, from any first guess."""
    budget, cap = 5_000_000, 4000
    best = min(cap, (budget - fixed) // 1000 // step * step)
    for guess in (step, 64 * step, cap):
        calls = []

        def peak(n):
            calls.append(n)
            return fixed + 1000 * n

        got = memory.largest_fitting_batch(guess, cap, step, budget, peak)
        assert got == best and len(calls) <= 4


def test_largest_fitting_batch_takes_a_cap_within_proportion_in_two_calls():
    """A first size whose peak, scaled in proportion, leaves the cap within the
    budget: the cap is measured next and taken (the program that then runs)."""
    calls = []

    def peak(n):
        calls.append(n)
        return 50_000 + 26_000 * n

    assert memory.largest_fitting_batch(32, 72, 1, 2_048_000, peak) == 72
    assert calls == [32, 72]


def test_largest_fitting_batch_steps_down_a_jump_and_refuses_the_impossible():
    """A peak that jumps (another program above 100 items) still gets a size that
    fits; one item per device over the budget is an error naming both."""

    def peak(n):
        return 1000 * n + (500_000 if n > 100 else 0)

    got = memory.largest_fitting_batch(64, 4096, 1, 300_000, peak)
    assert 64 <= got <= 100  # fits, and no smaller than the guess that fitted
    with pytest.raises(ValueError, match="one per device.*budget of 999"):
        memory.largest_fitting_batch(8, 64, 2, 999, peak)


@pytest.fixture(scope="module")
def chunk_peak():
    """Chunk size -> compiled peak of the sweep's chunk program at d = 512."""
    bandit = bandits.make_for_runner("linucb", K, DIM)
    env, params = make_synthetic(jax.random.key(0), DIM, K, pool_size=64)
    run = runner.make_run(bandit, env, HORIZON, checkpoints=(HORIZON,))
    run_chunk = jax.jit(sweep.make_chunk_runner(bandit, run, 0, share_init=False))
    cache = {}

    def peak(size):
        if size not in cache:

            def shapes(dtype):
                return jax.ShapeDtypeStruct((size,), dtype)

            fields = len(bandits.Hyper._fields)
            hyper = bandits.Hyper(*[shapes(jnp.float32)] * fields)
            distinct = bandits.Hyper(
                *[jax.ShapeDtypeStruct((1,), jnp.float32)] * fields
            )
            lowered = run_chunk.lower(
                params, hyper, shapes(jnp.uint32), None, distinct, shapes(jnp.int32)
            )
            cache[size] = memory.compiled_peak_bytes(lowered.compile())
        return cache[size]

    return bandit, peak


def test_auto_chunk_size_is_the_largest_compiled_chunk_that_fits(chunk_peak):
    """With the compiled peak, the chosen chunk fits the budget and one more
    learner would not; the state-only model alone picks fewer learners (it
    assumes 3x the state), and the measured peak is close to one state each."""
    bandit, peak = chunk_peak
    budget = 200 * 1024**2
    chunk = sweep.auto_chunk_size(bandit, HORIZON, 10_000, 1, budget, peak_bytes=peak)
    assert peak(chunk) <= budget < peak(chunk + 1)
    assert sweep.auto_chunk_size(bandit, HORIZON, 10_000, 1, budget) < chunk
    assert peak(chunk) <= 1.25 * chunk * sweep.state_bytes(bandit)
    # a sweep smaller than the chunk that fits runs whole, after one compile
    assert sweep.auto_chunk_size(bandit, HORIZON, 5, 1, budget, peak_bytes=peak) == 5


def test_run_grid_sizes_its_chunks_by_the_compiled_peak():
    """A budget of a few learners' peak: run_grid picks a chunk that fits, the
    results equal one explicit chunk's, and a budget under one learner is an
    error before anything runs."""
    dim = 64
    bandit = bandits.make_for_runner("linucb", K, dim, update_form="deferred")
    env, params = make_synthetic(jax.random.key(1), dim, K, pool_size=32)
    grid = sweep.build_grid("linucb", dict(alpha=(0.1, 1.0)), num_seeds=6)
    kwargs = dict(checkpoints=(HORIZON,), progress=False, pool_form="dense")
    budget = 5 * sweep.state_bytes(bandit)
    sized = sweep.run_grid(
        bandit, env, params, grid, HORIZON, memory_budget=budget, **kwargs
    )
    whole = sweep.run_grid(bandit, env, params, grid, HORIZON, chunk_size=12, **kwargs)
    np.testing.assert_array_equal(sized.action_counts, whole.action_counts)
    np.testing.assert_allclose(sized.regret, whole.regret, rtol=1e-6)
    with pytest.raises(ValueError, match="compiled peak"):
        sweep.run_grid(bandit, env, params, grid, HORIZON, memory_budget=1000, **kwargs)
