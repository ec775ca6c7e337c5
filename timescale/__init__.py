"""timescale: minimum-time point-to-point motion of serial arms under torque limits, tracked
with the dynamic time-scaling of trajectories (Moreno-Valenzuela, ISA Transactions 2006)."""

from importlib.metadata import PackageNotFoundError, version

from timescale.exceptions import TimescaleError

try:
    __version__ = version("timescale")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"

__all__ = ["TimescaleError", "__version__"]
