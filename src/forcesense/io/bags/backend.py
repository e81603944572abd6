"""rosbags, the library that opens bags, imported on first use.

rosbags (https://gitlab.com/ternaris/rosbags, ``pip install 'forcesense[ros]'``) is an
optional dependency: forcesense imports without it, and the bag readers and writers import it
through :func:`import_rosbags` when they first need it, which says how to install it.
"""

from __future__ import annotations

from types import ModuleType

from forcesense.errors import MissingDependencyError

__all__ = ["import_rosbags"]


def import_rosbags() -> tuple[ModuleType, ModuleType]:
    """``(rosbags.typesys, rosbags.highlevel)``, imported now.

    Raises:
        MissingDependencyError: rosbags is not installed (the message names the ``ros`` extra).
    """
    try:
        import rosbags.highlevel as highlevel
        import rosbags.typesys as typesys
    except ImportError:  # pragma: no cover - exercised without the extra only
        raise MissingDependencyError("rosbags", "ros") from None
    return typesys, highlevel
