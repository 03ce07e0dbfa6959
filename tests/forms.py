"""Shared check: one grid in both learner forms (dense inverses, pool coordinates)."""

import numpy as np

from mjx_bite.run import log_checkpoints
from mjx_bite.sweep import run_grid


def assert_forms_agree(bandit, env, params, grid, horizon, prior=None, atol=1e-4):
    """Runs the grid dense and pooled; both take the same actions, with the same
    regret up to float32 rounding. Returns (dense, pooled) Metrics."""
    dense, pooled = (
        run_grid(
            bandit,
            env,
            params,
            grid,
            horizon,
            checkpoints=log_checkpoints(horizon, 5),
            prior=prior,
            progress=False,
            record=True,
            pool_form=form,
        )
        for form in ("dense", "pooled")
    )
    np.testing.assert_array_equal(pooled.actions, dense.actions)
    np.testing.assert_allclose(pooled.regret, dense.regret, atol=atol)
    return dense, pooled
