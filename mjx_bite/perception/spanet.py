"""SPANet-style featurizer: conv trunk, two dense layers (the second of width d).

The network maps one RGB-D crop [R, R, 4] to its d-wide penultimate features
(ReLU output of the second dense layer) and, through a linear head, to logits
of the 6 per-action success rates and the item's major-axis endpoints (two
(x, y) points in crop units, [-1, 1] across the crop). Only the features become
bandit contexts; the head's success prediction is the "SPANet baseline".

Beyond SPANet, an optional linear food-identity head (``num_foods`` > 0) reads
the same features during training. Per-instance success targets from a few
noise seeds are noisy and many foods share a success profile, so the
success/endpoint objective alone leaves foods with similar profiles on top of
each other in feature space (a nearest-centroid probe then mixes them up); the
identity term keeps them apart. ``num_foods=0`` gives the plain SPANet network.

Input channels are standardised with per-channel statistics of the training
crops, stored in the model (not trained).

References:
  Feng et al., "Robot-Assisted Feeding: Generalizing Skewering Strategies
  across Food Items on a Realistic Plate", ISRR 2019 (SPANet).
  Gordon et al., "Adaptive Robot-Assisted Feeding: An Online Learning
  Framework for Acquiring Previously-Unseen Food Items", IROS 2020.
"""

from __future__ import annotations

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp

NUM_ACTIONS = 6
NUM_ENDPOINT_COORDS = 4


class SpaNetOutput(NamedTuple):
    """Outputs for one crop."""

    features: jax.Array  # [d] float32, ReLU penultimate layer
    success_logits: jax.Array  # [6] float32, sigmoid gives success rates
    endpoints: jax.Array  # [4] float32, (x0, y0, x1, y1) in crop units
    food_logits: jax.Array  # [num_foods] float32 (empty without a food head)


class SpaNet(eqx.Module):
    """Conv trunk -> dense(hidden) -> dense(d) -> head(6 + 4)."""

    convs: tuple[eqx.nn.Conv2d, ...]
    dense1: eqx.nn.Linear
    dense2: eqx.nn.Linear
    head: eqx.nn.Linear
    food_head: eqx.nn.Linear | None
    in_mean: jax.Array  # [4] per-channel input mean (training crops)
    in_std: jax.Array  # [4] per-channel input std

    def __init__(
        self,
        key: jax.Array,
        dim: int,
        resolution: int,
        channels: tuple[int, ...] = (16, 32, 32),
        hidden: int = 256,
        in_channels: int = 4,
        num_foods: int = 0,
    ):
        """Initialises the network.

        Args:
          key: typed PRNG key.
          dim: feature width d (second dense layer).
          resolution: crop side R; must be divisible by 2**len(channels).
          channels: output channels of the stride-2 3x3 conv layers.
          hidden: width of the first dense layer.
          in_channels: input channels (RGB-D: 4).
          num_foods: classes of the training-only food-identity head (0: none).
        """
        if dim < 1 or hidden < 1:
            raise ValueError(f"dim and hidden must be >= 1, got {dim}, {hidden}")
        if resolution % (2 ** len(channels)):
            raise ValueError(
                f"resolution {resolution} not divisible by 2**{len(channels)}"
            )
        keys = jax.random.split(key, len(channels) + 4)
        sizes = (in_channels, *channels)
        self.convs = tuple(
            eqx.nn.Conv2d(c_in, c_out, 3, stride=2, padding=1, key=k)
            for c_in, c_out, k in zip(sizes[:-1], sizes[1:], keys)
        )
        side = resolution // 2 ** len(channels)
        flat = channels[-1] * side * side
        self.dense1 = eqx.nn.Linear(flat, hidden, key=keys[-4])
        self.dense2 = eqx.nn.Linear(hidden, dim, key=keys[-3])
        self.head = eqx.nn.Linear(dim, NUM_ACTIONS + NUM_ENDPOINT_COORDS, key=keys[-2])
        self.food_head = (
            eqx.nn.Linear(dim, num_foods, key=keys[-1]) if num_foods > 0 else None
        )
        self.in_mean = jnp.zeros(in_channels, jnp.float32)
        self.in_std = jnp.ones(in_channels, jnp.float32)

    @property
    def dim(self) -> int:
        """Feature width d."""
        return self.dense2.out_features

    def features(self, rgbd: jax.Array) -> jax.Array:
        """Penultimate features [d] of one crop rgbd [R, R, 4]."""
        mean = jax.lax.stop_gradient(self.in_mean)
        std = jax.lax.stop_gradient(self.in_std)
        h = jnp.transpose((rgbd - mean[None, None]) / std[None, None], (2, 0, 1))
        for conv in self.convs:
            h = jax.nn.relu(conv(h))
        h = jax.nn.relu(self.dense1(h.reshape(-1)))
        return jax.nn.relu(self.dense2(h))

    def heads(self, feats: jax.Array) -> SpaNetOutput:
        """Head outputs read from features [d] (training feeds them dropped out)."""
        out = self.head(feats)
        food = (
            self.food_head(feats)
            if self.food_head is not None
            else jnp.zeros(0, jnp.float32)
        )
        return SpaNetOutput(feats, out[:NUM_ACTIONS], out[NUM_ACTIONS:], food)

    def __call__(self, rgbd: jax.Array) -> SpaNetOutput:
        """Features and head outputs of one crop rgbd [R, R, 4]."""
        return self.heads(self.features(rgbd))


def with_input_stats(net: SpaNet, mean: jax.Array, std: jax.Array) -> SpaNet:
    """Returns ``net`` with per-channel input statistics [4] set."""
    std = jnp.maximum(jnp.asarray(std, jnp.float32), 1e-6)
    net = eqx.tree_at(lambda n: n.in_mean, net, jnp.asarray(mean, jnp.float32))
    return eqx.tree_at(lambda n: n.in_std, net, std)


def predict(net: SpaNet, rgbd: jax.Array) -> SpaNetOutput:
    """Batched forward pass: rgbd [B, R, R, 4] -> SpaNetOutput with [B] leading."""
    return jax.vmap(net)(rgbd)
