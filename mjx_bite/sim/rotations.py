"""Rotation matrices about the coordinate axes (traceable, vmappable)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def rot_x(a: jax.Array) -> jax.Array:
    """[3, 3] rotation by angle a [] (rad) about x."""
    c, s = jnp.cos(a), jnp.sin(a)
    z, o = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack(
        [jnp.stack([o, z, z]), jnp.stack([z, c, -s]), jnp.stack([z, s, c])]
    )


def rot_y(a: jax.Array) -> jax.Array:
    """[3, 3] rotation by angle a [] (rad) about y."""
    c, s = jnp.cos(a), jnp.sin(a)
    z, o = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack(
        [jnp.stack([c, z, s]), jnp.stack([z, o, z]), jnp.stack([-s, z, c])]
    )


def rot_z(a: jax.Array) -> jax.Array:
    """[3, 3] rotation by angle a [] (rad) about z."""
    c, s = jnp.cos(a), jnp.sin(a)
    z, o = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack(
        [jnp.stack([c, -s, z]), jnp.stack([s, c, z]), jnp.stack([z, z, o])]
    )
