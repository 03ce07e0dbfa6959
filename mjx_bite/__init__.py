"""mjx_bite: vmapped contextual bandits and MJX skewering for robot feeding."""

from mjx_bite import bandits
from mjx_bite.constants import VERSION
from mjx_bite.stream import replay

__version__ = VERSION


def run_sweep(config):
    """Runs a sweep config (ConfigDict or file path); returns summary rows (DataFrame).

    Imported lazily: it pulls in the environments and pandas, which the bandit core
    does not need.
    """
    from mjx_bite.api import run_sweep as _run_sweep

    return _run_sweep(config)


__all__ = ["bandits", "replay", "run_sweep", "__version__"]
