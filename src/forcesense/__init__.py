"""forcesense: a sense of touch for robots.

The public API is small: the wrench algebra every level shares, the errors, and one entry point
per level (the F/T sensor level for now: :mod:`forcesense.ftsensor`).
"""

from forcesense import _moved
from forcesense.errors import ForcesenseError
from forcesense.spatial import Wrench, transform_wrench, wrench_adjoint

_moved.install()

__version__ = "0.2.0"

__all__ = ["ForcesenseError", "Wrench", "__version__", "transform_wrench", "wrench_adjoint"]
