"""saltation: particle-scale simulation of wind-blown sand over thin mobile layers.

The compiled core (``saltation._core``) owns the particle arrays and the time
step loop; this package adds configuration, bed preparation, measurements,
the flux law (``saltation.law``) and the command line.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("saltation")
except PackageNotFoundError:  # running from a source tree
    __version__ = "0.0.0+unknown"
