"""Registered bandit environments: synthetic, table, live, logged.

Each environment module defines a Spec NamedTuple (its fields and their
defaults: the default config), ``validate(spec, dims, num_arms, horizon)``
(a ValueError naming the field, before any compute) and
``make(spec, dim, *, num_arms, cache_dir, horizon, prior_form) -> (Env, params,
prior or None)``. REGISTRY collects them by name, like MuJoCo Playground's
registries; ``mjx_bite.specs.env_spec`` turns a config's ``env`` into a Spec.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

from mjx_bite.envs import live, logged, synthetic, table


class EnvEntry(NamedTuple):
    """One registered environment."""

    spec: type  # NamedTuple of the env's fields, with defaults
    validate: Callable[..., None]  # (spec, dims, num_arms, horizon) -> None
    make: Callable[..., tuple]  # (spec, dim, **kw) -> (Env, params, Prior | None)


REGISTRY: dict[str, EnvEntry] = {
    "synthetic": EnvEntry(synthetic.SyntheticSpec, synthetic.validate, synthetic.make),
    "table": EnvEntry(table.TableEnvSpec, table.validate, table.make),
    "live": EnvEntry(live.LiveSpec, live.validate, live.make),
    "logged": EnvEntry(logged.LoggedSpec, logged.validate, logged.make),
}


def entry(name: str) -> EnvEntry:
    """The registered environment `name`, or ValueError naming the known ones."""
    if name not in REGISTRY:
        raise ValueError(f"env.name: unknown {name!r}; known: {sorted(REGISTRY)}")
    return REGISTRY[name]


def make(name: str, spec: Any, dim: int, **kwargs) -> tuple:
    """(Env, params, Prior or None) of the registered environment `name`."""
    return entry(name).make(spec, dim, **kwargs)


__all__ = ["REGISTRY", "EnvEntry", "entry", "make"]
