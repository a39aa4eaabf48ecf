"""snakesweep: batched MuJoCo / MJX parameter sweeps of the T2 Snake-3 snake robot."""
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("snakesweep")
except PackageNotFoundError:  # a source tree that is not installed
    __version__ = "unknown"
