"""A 1-D device mesh over one batch axis (learners or rollouts).

Batches are independent along that axis, so sharding it over every visible
device needs no communication until results are gathered; with one device (or a
CPU) the same code runs unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

AXIS = "batch"


class BatchMesh:
    """Shardings that split a leading batch axis over `devices` (default: all)."""

    def __init__(self, devices: Sequence[jax.Device] | None = None):
        self.devices = list(devices or jax.devices())
        mesh = Mesh(np.asarray(self.devices), (AXIS,))
        self.split = NamedSharding(mesh, PartitionSpec(AXIS))
        self.replicated = NamedSharding(mesh, PartitionSpec())

    @property
    def size(self) -> int:
        """Number of devices."""
        return len(self.devices)

    def round_up(self, n: int) -> int:
        """Smallest multiple of the device count >= n."""
        return -(-int(n) // self.size) * self.size

    def shard(self, tree: Any) -> Any:
        """Puts every leaf with its leading axis split over the devices."""
        return jax.device_put(tree, self.split)

    def replicate(self, tree: Any) -> Any:
        """Puts every leaf whole on every device."""
        return jax.device_put(tree, self.replicated)

    @staticmethod
    def gather(tree: Any) -> Any:
        """Device arrays -> host numpy; across hosts every process gets it all."""
        if jax.process_count() > 1:
            from jax.experimental import multihost_utils

            return multihost_utils.process_allgather(tree, tiled=True)
        return jax.device_get(tree)


def from_first_process(values: np.ndarray) -> np.ndarray:
    """values as the first process holds them, on every process.

    Processes that run collectives together must take the same branches; a
    choice read from files only the first process writes (the paper's finished
    stages) is broadcast from it. With one process: values as they are.
    """
    values = np.asarray(values)
    if jax.process_count() == 1:
        return values
    from jax.experimental import multihost_utils

    # the broadcast sums the source's values with zeros: bools travel as ints
    sent = values.astype(np.int32) if values.dtype == bool else values
    return np.asarray(multihost_utils.broadcast_one_to_all(sent)).astype(values.dtype)
