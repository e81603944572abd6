"""forcesense: a sense of touch for robots.

The public API is small: the wrench algebra every level shares and the errors here, then one
face per level (:mod:`forcesense.ftsensor`, :mod:`forcesense.sensorless`, :mod:`forcesense.learned`,
:mod:`forcesense.tactile`, :mod:`forcesense.io`, ...); ``docs/api.md`` lists them all.
"""

from forcesense._moved import install as _install_moved_paths
from forcesense.errors import ForcesenseError
from forcesense.spatial import Wrench, transform_wrench, wrench_adjoint

_install_moved_paths()

__version__ = "0.2.0"

__all__ = ["ForcesenseError", "Wrench", "__version__", "transform_wrench", "wrench_adjoint"]
