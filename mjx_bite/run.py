"""One learner over T rounds of an environment: a single jitted lax.scan."""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from mjx_bite import round_blocks
from mjx_bite.bandits.base import Bandit, Hyper, Prior


class Round(NamedTuple):
    """What one round shows the learner, plus what the metrics need."""

    context: jax.Array  # [d] float32
    mean_loss: jax.Array  # [K] float32 expected loss of each arm
    info: Any  # env-specific pytree (instance index, row index, ...)
    # [] expected loss of the arm a reference policy (the best linear policy) picks
    # here, or None when the env has no reference.
    linear_loss: Any = None
    # [] int32 row of `context` in the env's context_pool (None without a pool):
    # what a pooled learner (bandits/pooled.py) reads instead of the context
    index: Any = None


class Env(NamedTuple):
    """A bandit environment as pure functions (gymnax style); params are a pytree.

    Attributes:
      num_arms: K.
      dim: context width d.
      reset: (key, params) -> env_state, once per learner run.
      observe: (key, params, env_state, t) -> Round for round t (0-based).
      loss: (key, params, env_state, round, action) -> [] realised loss.
      context_pool: None, or (params) -> [m, d] every context the env can show
        (host arrays; m is static), with Round.index the row shown. Learners
        may then run in pool coordinates (`sweep.run_grid`'s pool_form).
    """

    num_arms: int
    dim: int
    reset: Callable[..., Any]
    observe: Callable[..., Round]
    loss: Callable[..., jax.Array]
    context_pool: Callable[..., Any] | None = None


def check_rows(
    contexts: tuple[str, np.ndarray], table: tuple[str, np.ndarray], axes: str
) -> None:
    """Raises ValueError unless an env's inputs are [N, d] contexts and a row table.

    Args:
      contexts: (name, array) that must be [N, d].
      table: (name, array) of one entry per context row, e.g. losses [N, K].
      axes: the table's shape letters, first the rows' ("TK", "NKS").
    """
    (c_name, c), (t_name, t) = contexts, table
    if c.ndim != 2 or t.ndim != len(axes):
        raise ValueError(
            f"{c_name} must be [{axes[0]}, d] and {t_name} [{', '.join(axes)}]; "
            f"got {c.shape} and {t.shape}"
        )
    if c.shape[0] != t.shape[0]:
        raise ValueError(
            f"{c_name} have {c.shape[0]} rows but {t_name} have {t.shape[0]} rows"
        )


class Metrics(NamedTuple):
    """Per-learner results, reduced on device. C checkpoints, K arms, T rounds."""

    regret: jax.Array  # [C] cumulative pseudo-regret after checkpoints[c] rounds
    cum_loss: jax.Array  # [] total realised loss
    optimal_frac: jax.Array  # [] fraction of rounds whose arm had the least mean loss
    final_success: jax.Array  # [] mean of 1 - loss over the last ceil(T/10) rounds
    action_counts: jax.Array  # [K] int32
    actions: jax.Array | None  # [T] int32, only with record=True
    losses: jax.Array | None  # [T] float32 realised losses, only with record=True
    regret_trace: jax.Array | None  # [T] cumulative pseudo-regret, only with record
    # [C] cumulative regret against the env's best linear policy (None without one)
    regret_linear: jax.Array | None = None


class _Step(NamedTuple):
    action: jax.Array  # [] int32
    loss: jax.Array  # [] float32 realised
    regret: jax.Array  # [] float32 instantaneous pseudo-regret
    optimal: jax.Array  # [] bool
    regret_linear: jax.Array | None = None  # [] against the linear reference


class _Carry(NamedTuple):
    agent: Any
    env_state: Any


def log_checkpoints(horizon: int, num: int = 40) -> tuple[int, ...]:
    """Roughly log-spaced round counts in [1, horizon], always ending at horizon."""
    if horizon < 1:
        raise ValueError(f"horizon must be >= 1, got {horizon}")
    pts = np.unique(np.round(np.logspace(0, np.log10(horizon), num)).astype(int))
    return tuple(int(p) for p in np.unique(np.append(pts, horizon)))


def split_run_key(key: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(key_reset, key_rounds, key_agent): the env's keys never depend on the agent."""
    key_env, key_agent = jax.random.split(key)
    key_reset, key_rounds = jax.random.split(key_env)
    return key_reset, key_rounds, key_agent


def round_keys(key_rounds: jax.Array, t: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Keys for observe and loss in round t, from the run's env keys alone."""
    key_observe, key_loss = jax.random.split(jax.random.fold_in(key_rounds, t))
    return key_observe, key_loss


def make_run(
    bandit: Bandit,
    env: Env,
    horizon: int,
    *,
    checkpoints: Sequence[int] | None = None,
    record: bool = False,
    refresh_every: int = 256,
) -> Callable[..., Metrics]:
    """Builds run(env_params, hyper, key, prior, agent) -> Metrics for one learner.

    The key is split once into env keys and key_agent; the context, outcome and
    food streams come from the env keys alone, so every hyperparameter value sees the
    same rounds for the same seed (common random numbers). Rounds run as a scan
    over blocks of `refresh_every` rounds, with the learner's `refresh` between
    blocks and its `restore`, if any, every `restore_every` rounds instead
    (mjx_bite/round_blocks.py: static scans, no lax.cond, which vmap would turn
    into doing both branches).

    Args:
      bandit: the learner.
      env: the environment.
      horizon: T, static.
      checkpoints: 1-based round counts at which to report cumulative regret
        (default: log-spaced).
      record: also return per-round actions, losses and regret.
      refresh_every: rounds between learner refreshes (static; capped at the
        learner's `max_refresh_every`).

    Returns:
      A pure function, to be jitted and vmapped by the caller. Its `agent`, when
      given, is the learner's initial state (what `bandit.init(hyper, prior)`
      returns), so a caller can build it once for many learners that share it.
    """
    if env.num_arms != bandit.num_arms or env.dim != bandit.dim:
        raise ValueError(
            f"environment has K={env.num_arms}, d={env.dim} but the learner was made "
            f"with K={bandit.num_arms}, d={bandit.dim}"
        )
    if bandit.takes_index and env.context_pool is None:
        raise ValueError(
            f"{bandit.name} in pool coordinates needs an env with a context_pool "
            "(a finite set of contexts, e.g. an outcome table's instances)"
        )
    checkpoints = tuple(checkpoints or log_checkpoints(horizon))
    if min(checkpoints) < 1 or max(checkpoints) > horizon:
        raise ValueError(f"checkpoints must lie in [1, {horizon}], got {checkpoints}")
    # a learner with a bounded buffer (LinUCB's deferred updates) caps the block
    block, per_restore = round_blocks.blocks_of(bandit, horizon, refresh_every)
    last = max(1, -(-horizon // 10))

    def run(
        env_params: Any,
        hp: Hyper,
        key: jax.Array,
        prior: Prior | None = None,
        agent: Any = None,
    ):
        key_reset, key_rounds, key_agent = split_run_key(key)
        env_state = env.reset(key_reset, env_params)
        if agent is None:
            agent = bandit.init(hp, prior)
        carry = _Carry(agent, env_state)

        def one_round(carry: _Carry, t: jax.Array):
            key_observe, key_loss = round_keys(key_rounds, t)
            rnd = env.observe(key_observe, env_params, carry.env_state, t)
            key_select = jax.random.fold_in(key_agent, t)
            # a pooled learner reads the context's row in the pool, not the context
            x = rnd.index if bandit.takes_index else rnd.context
            action, prob = bandit.select(key_select, carry.agent, x, hp)
            loss = env.loss(key_loss, env_params, carry.env_state, rnd, action)
            agent = bandit.update(carry.agent, x, action, loss, prob, hp)
            best = jnp.min(rnd.mean_loss)
            step = _Step(
                action=action,
                loss=jnp.asarray(loss, jnp.float32),
                regret=rnd.mean_loss[action] - best,
                optimal=rnd.mean_loss[action] <= best,
                regret_linear=None
                if rnd.linear_loss is None
                else rnd.mean_loss[action] - rnd.linear_loss,
            )
            return carry._replace(agent=agent), step

        def refreshed(carry: _Carry) -> _Carry:
            return carry._replace(agent=bandit.refresh(carry.agent, hp))

        def restored(carry: _Carry) -> _Carry:
            return carry._replace(agent=bandit.restore(carry.agent, hp))

        ts = jnp.arange(horizon, dtype=jnp.int32)
        carry, steps = round_blocks.scan_rounds(
            one_round, carry, ts, horizon, block, per_restore, refreshed, restored
        )
        return summarize(steps, checkpoints, bandit.num_arms, last, record)

    return run


def summarize(
    steps: _Step, checkpoints: tuple[int, ...], num_arms: int, last: int, record: bool
) -> Metrics:
    """Reduces per-round steps [T] to Metrics on device."""
    regret_trace = jnp.cumsum(steps.regret)
    idx = jnp.asarray(checkpoints, jnp.int32) - 1
    counts = jnp.zeros((num_arms,), jnp.int32).at[steps.action].add(1)
    return Metrics(
        regret=regret_trace[idx],
        cum_loss=jnp.sum(steps.loss),
        optimal_frac=jnp.mean(steps.optimal.astype(jnp.float32)),
        final_success=1.0 - jnp.mean(steps.loss[-last:]),
        action_counts=counts,
        actions=steps.action if record else None,
        losses=steps.loss if record else None,
        regret_trace=regret_trace if record else None,
        regret_linear=None
        if steps.regret_linear is None
        else jnp.cumsum(steps.regret_linear)[idx],
    )


@functools.partial(jax.jit, static_argnums=(0, 3, 4))
def run_baselines(
    env: Env, env_params: Any, keys: jax.Array, horizon: int, checkpoints: tuple
) -> dict[str, Metrics]:
    """Uniform-random and oracle (best expected arm) policies on the same streams.

    The uniform policy's regret is its expected regret (mean over arms minus the
    best), which has no sampling noise; its losses, success and action counts come
    from the arms it actually drew.

    Args:
      env: the environment.
      env_params: its params.
      keys: [S] learner keys (the same seeds as the learners: same streams).
      horizon: T.
      checkpoints: as in make_run.

    Returns:
      {"uniform": Metrics [S], "oracle": Metrics [S]}.
    """
    last = max(1, -(-horizon // 10))

    def one(key):
        key_reset, key_rounds, key_agent = split_run_key(key)
        env_state = env.reset(key_reset, env_params)

        def one_round(_, t):
            key_observe, key_loss = round_keys(key_rounds, t)
            rnd = env.observe(key_observe, env_params, env_state, t)
            best_arm = jnp.argmin(rnd.mean_loss).astype(jnp.int32)
            rand_arm = jax.random.randint(
                jax.random.fold_in(key_agent, t), (), 0, env.num_arms, jnp.int32
            )
            best = rnd.mean_loss[best_arm]
            steps = {}
            for name, arm in (("uniform", rand_arm), ("oracle", best_arm)):
                loss = env.loss(key_loss, env_params, env_state, rnd, arm)
                regret = jnp.mean(rnd.mean_loss) - best if name == "uniform" else 0.0
                steps[name] = _Step(
                    arm,
                    jnp.asarray(loss, jnp.float32),
                    jnp.asarray(regret, jnp.float32),
                    rnd.mean_loss[arm] <= best,
                )
            return None, steps

        _, steps = jax.lax.scan(one_round, None, jnp.arange(horizon, dtype=jnp.int32))
        return {
            name: summarize(s, checkpoints, env.num_arms, last, record=False)
            for name, s in steps.items()
        }

    return jax.vmap(one)(keys)
