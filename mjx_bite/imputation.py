"""Full loss vectors for logged rows: direct method (DM) and doubly robust (DR).

The published simulator (Gordon et al.) turns each logged row into a full loss
vector by doubly robust imputation over a per-food direct-method model;
`impute_dm` and `impute_dr` compute both exactly (numpy, float64), and
`impute_arrays` is the jittable, vmappable form used by the bias/variance study.

References:
  Gordon, Rajan, Srinivasa and Ye, "Adaptive Robot-Assisted Feeding: An Online
  Learning Framework for Acquiring Previously-Unseen Food Items" (IROS 2020).
  Dudik, Langford and Li, "Doubly Robust Policy Evaluation and Learning" (ICML 2011).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.logged import NUM_ARMS, LoggedData, check_logged


def _food_action_means(
    food_id: np.ndarray,
    action: np.ndarray,
    loss: np.ndarray,
    num_foods: int,
    num_arms: int,
) -> np.ndarray:
    """Per-(food, action) mean loss [F, K], float64, with the food-mean fallback."""
    cell = food_id * num_arms + action
    total = np.bincount(cell, weights=loss, minlength=num_foods * num_arms)
    count = np.bincount(cell, minlength=num_foods * num_arms).astype(np.float64)
    total = total.reshape(num_foods, num_arms)
    count = count.reshape(num_foods, num_arms)
    food_mean = total.sum(1) / count.sum(1)
    return np.where(count > 0, total / np.maximum(count, 1.0), food_mean[:, None])


def impute_dm(data: LoggedData, num_arms: int = NUM_ARMS) -> np.ndarray:
    """Direct-method loss vectors: the per-food mean observed loss of each action.

    l_hat(f, a) is the mean of `loss` over rows of food f with action a (unweighted,
    over the whole dataset, the row itself included, as in the published simulator).
    A (food, action) pair never logged falls back to the food's mean loss over all of
    its rows, the least informative estimate the per-food model allows.

    Args:
      data: LoggedData with n rows.
      num_arms: K.

    Returns:
      [n, K] float64, row i = l_hat(food_i, .).
    """
    data = check_logged(data, num_arms=num_arms)
    names, food_id = np.unique(data.food, return_inverse=True)
    l_hat = _food_action_means(
        food_id, data.action, data.loss.astype(np.float64), names.size, num_arms
    )
    return l_hat[food_id]


def impute_dr(data: LoggedData, num_arms: int = NUM_ARMS) -> np.ndarray:
    """Doubly robust loss vectors of the published simulator.

    l_DR[a] = l_hat(food, a) + (l_obs - l_hat(food, a)) * 1[a = a_obs] / p, with l_hat
    from `impute_dm`. Under uniform logging (p = 1/K) the correction is K * (...).

    Args:
      data: LoggedData with n rows.
      num_arms: K.

    Returns:
      [n, K] float64.
    """
    data = check_logged(data, num_arms=num_arms)
    dm = impute_dm(data, num_arms=num_arms)
    rows = np.arange(dm.shape[0])
    p = data.propensity.astype(np.float64)
    dr = dm.copy()
    dr[rows, data.action] += (data.loss.astype(np.float64) - dm[rows, data.action]) / p
    return dr


def impute_arrays(
    food_id: jax.Array,
    action: jax.Array,
    loss: jax.Array,
    propensity: jax.Array,
    num_foods: int,
    num_arms: int = NUM_ARMS,
) -> tuple[jax.Array, jax.Array]:
    """Jittable DM and DR imputation for one dataset (vmap for many).

    Same definitions as `impute_dm` / `impute_dr`, on integer food ids. A food with
    no rows at all gets l_hat = 0 (it is never looked up).

    Args:
      food_id: [n] int32 in 0..num_foods-1.
      action: [n] int32 in 0..K-1.
      loss: [n] float observed loss.
      propensity: [n] float in (0, 1].
      num_foods: F (static).
      num_arms: K (static).

    Returns:
      (dm, dr), each [n, K] in loss's dtype.
    """
    dtype = loss.dtype
    one_hot = jax.nn.one_hot(action, num_arms, dtype=dtype)  # [n, K]
    per_food = jax.nn.one_hot(food_id, num_foods, dtype=dtype)  # [n, F]
    total = per_food.T @ (one_hot * loss[:, None])  # [F, K]
    count = per_food.T @ one_hot  # [F, K]
    food_mean = total.sum(1) / jnp.maximum(count.sum(1), jnp.ones((), dtype))
    l_hat = jnp.where(
        count > 0, total / jnp.maximum(count, jnp.ones((), dtype)), food_mean[:, None]
    )
    dm = l_hat[food_id]
    l_hat_obs = jnp.take_along_axis(dm, action[:, None], axis=1)[:, 0]
    dr = dm + one_hot * ((loss - l_hat_obs) / propensity.astype(dtype))[:, None]
    return dm, dr
