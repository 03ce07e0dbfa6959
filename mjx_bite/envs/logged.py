"""The logged environment: replay of logged bandit rows with imputed loss vectors.

As the published simulator did, each logged row gets a full loss vector (doubly
robust or direct-method imputation), and a run replays the rows without
replacement.
"""

from __future__ import annotations

import os
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite.imputation import impute_dm, impute_dr
from mjx_bite.logged import LoggedData, check_logged
from mjx_bite.run import Env, Round

IMPUTATIONS = ("dr", "dm")


class LoggedParams(NamedTuple):
    """Arrays of a LoggedEnv. n logged rows, K arms, d context width."""

    features: jax.Array  # [n, d] float32 context of each row
    imputed: jax.Array  # [n, K] float32 imputed full loss vector of each row
    food: jax.Array  # [n] int32 food index of each row (index into sorted names)


def logged_params(
    data: LoggedData, imputation: str = "dr", num_arms: int = 6
) -> LoggedParams:
    """Imputes a full loss vector per logged row, as the published simulator did.

    Args:
      data: a logged dataset of n rows (validated with `check_logged`).
      imputation: "dr" (doubly robust, the published simulator) or "dm" (per-food
        direct method).
      num_arms: K.

    Returns:
      LoggedParams; mean_loss and the realised loss of a round are both the imputed
      vector, so pseudo-regret is measured against the imputed best action.
    """
    if imputation not in IMPUTATIONS:
        raise ValueError(f"imputation must be one of {IMPUTATIONS}, got {imputation!r}")
    data = check_logged(data, num_arms=num_arms)
    impute = impute_dr if imputation == "dr" else impute_dm
    vectors = impute(data, num_arms=num_arms)
    _, food_id = np.unique(data.food, return_inverse=True)
    return LoggedParams(
        jnp.asarray(data.x, jnp.float32),
        jnp.asarray(vectors, jnp.float32),
        jnp.asarray(food_id, jnp.int32),
    )


def make_logged_env(dim: int, num_arms: int = 6, horizon: int | None = None) -> Env:
    """Replays logged rows without replacement: one permutation per run.

    reset draws a permutation of the n rows from its key; round t shows row perm[t],
    its context and imputed loss vector; the loss of the chosen action is its
    imputed entry (deterministic given the row).

    Args:
      dim: context width d (must equal the data's).
      num_arms: K.
      horizon: the run's T; when given, reset checks T <= n while tracing (a clear
        ValueError before compile). Without it rows repeat cyclically after n rounds.

    Returns:
      An Env whose state is the permutation [n] int32.
    """

    def reset(key, params: LoggedParams):
        n, d = params.features.shape
        k = params.imputed.shape[1]
        if d != dim or k != num_arms:
            raise ValueError(
                f"logged data has d={d}, K={k} but the env was made with "
                f"d={dim}, K={num_arms}"
            )
        if horizon is not None and horizon > n:
            raise ValueError(
                f"horizon {horizon} exceeds the {n} logged rows (rows are drawn "
                "without replacement)"
            )
        return jax.random.permutation(key, n).astype(jnp.int32)

    def observe(key, params: LoggedParams, perm, t):
        del key
        row = perm[t % perm.shape[0]]
        return Round(params.features[row], params.imputed[row], row, index=row)

    def loss(key, params: LoggedParams, perm, rnd: Round, action):
        del key, perm
        return params.imputed[rnd.info, action]

    def context_pool(params: LoggedParams):
        return np.asarray(params.features)

    return Env(num_arms, dim, reset, observe, loss, context_pool)


class LoggedSpec(NamedTuple):
    """Fields of the registered "logged" environment."""

    path: str = ""  # the logged data file (.csv or .npz; mjx_bite.logged schema)
    imputation: str = "dr"  # "dr" (doubly robust) or "dm" (per-food direct method)
    horizon: int | None = None  # rows a run replays (default: the run's horizon)


def validate(spec: LoggedSpec, dims, num_arms: int, horizon: int) -> None:
    """ValueError naming a bad field: no or missing file, d or horizon off the data."""
    from mjx_bite.logged import load_logged

    if not spec.path:
        raise ValueError(
            "env.path: the logged environment needs a data file (.csv or .npz), "
            "e.g. --config.base.env.path=logged.csv"
        )
    path = os.path.expanduser(str(spec.path))
    if not os.path.exists(path):
        raise ValueError(f"env.path: no such file {path!r}")
    if spec.imputation not in IMPUTATIONS:
        raise ValueError(
            f"env.imputation must be one of {IMPUTATIONS}, got {spec.imputation!r}"
        )
    data = load_logged(path, num_arms=num_arms)
    n, d = data.x.shape
    for dim in dims:
        if dim != d:
            raise ValueError(f"{path}: logged contexts have d={d}, not dim={dim}")
    rounds = horizon if spec.horizon is None else int(spec.horizon)
    if rounds > n:
        raise ValueError(
            f"{path}: horizon {rounds} exceeds the {n} logged rows (rows are "
            "drawn without replacement)"
        )


def make(
    spec: LoggedSpec,
    dim: int,
    *,
    num_arms: int = 6,
    horizon: int | None = None,
    **unused,
) -> tuple[Env, LoggedParams, None]:
    """(Env, LoggedParams, None) of the logged data at spec.path.

    spec.horizon, when set, stands in for a run's horizon (checked against the
    number of rows).
    """
    del unused  # cache_dir, prior_form: the data is the file, no prior
    from mjx_bite.logged import load_logged

    path = os.path.expanduser(str(spec.path))
    data = load_logged(path, num_arms=num_arms)
    params = logged_params(data, str(spec.imputation), num_arms)
    horizon = horizon if horizon is not None else spec.horizon
    n = int(params.features.shape[0])
    if horizon is not None and int(horizon) > n:
        raise ValueError(
            f"{path}: horizon {int(horizon)} exceeds the {n} logged rows (rows are "
            "drawn without replacement)"
        )
    if int(params.features.shape[1]) != dim:
        raise ValueError(
            f"{path}: logged contexts have d={int(params.features.shape[1])}, "
            f"but dim={dim} was asked for"
        )
    env = make_logged_env(dim, num_arms, None if horizon is None else int(horizon))
    return env, params, None
