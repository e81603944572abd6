"""Import paths that moved in 0.2.0: importing one fails with a message naming the new path.

For one release, ``import forcesense.replay`` (and every other old module path listed in
:data:`MOVED_MODULES`) raises :class:`MovedError` (a :class:`ModuleNotFoundError`) that says
where the module went; names that were renamed inside a package say so through
:func:`moved_name`. The CHANGELOG lists the same table.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from collections.abc import Callable, Sequence
from types import ModuleType

_S = "forcesense.sensorless."

MOVED_MODULES: dict[str, str] = {
    "forcesense.replay": _S + "replay",
    _S + "samples": _S + "estimation.samples",
    _S + "inputs": _S + "estimation.inputs",
    _S + "filters": _S + "estimation.filters",
    _S + "estimator": _S + "estimation.estimator",
    _S + "observer": _S + "estimation.observer",
    _S + "residual": _S + "estimation.residual",
    _S + "observability": _S + "contact.observability",
    _S + "localization": _S + "contact.localization",
    _S + "multicontact": _S + "contact.multicontact",
    _S + "tracking": _S + "contact.tracking",
    _S + "collision": _S + "events",
    _S + "intent": _S + "events.intent",
    _S + "monitor": _S + "events.monitor",
    _S + "strokes": _S + "touch.strokes",
    _S + "buttons": _S + "touch.buttons",
    _S + "stroke_recognition": _S + "touch.recognition",
    _S + "gestures": _S + "touch",
    "forcesense.io._toml": "forcesense.io.schema",
    "forcesense.io.bag_errors": "forcesense.io.bags.errors",
    "forcesense.io.bag_types": "forcesense.io.bags.types",
    "forcesense.io.bag_decode": "forcesense.io.bags.decode",
    "forcesense.io.bag_mapping": "forcesense.io.bags.mapping",
    "forcesense.io.bag_source": "forcesense.io.bags.source",
    "forcesense.io.bag_signals": "forcesense.io.bags.signals",
    "forcesense.io.bag_write": "forcesense.io.bags.write",
    "forcesense.io.bag_scan": "forcesense.io.bags.scan",
    "forcesense.io.log_mapping": "forcesense.io.logs",
    "forcesense.io.log_read": "forcesense.io.logs",
    "forcesense.io.log_align": "forcesense.io.logs",
}
"""Old module path → new module path (0.1 → 0.2)."""


class MovedError(ModuleNotFoundError):
    """An import of a path that moved; the message names the new one."""


class _MovedFinder(importlib.abc.MetaPathFinder):
    """Refuses the old module paths before the regular finders look for them."""

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None,
        target: ModuleType | None = None,
    ) -> importlib.machinery.ModuleSpec | None:
        new = MOVED_MODULES.get(fullname)
        if new is None:
            return None
        raise MovedError(
            f"{fullname} moved to {new} in forcesense 0.2.0; import from {new} "
            "(or from the package face, e.g. forcesense.sensorless); see CHANGELOG.md",
            name=fullname,
        )


def install() -> None:
    """Put the finder first on :data:`sys.meta_path` (once)."""
    if not any(isinstance(f, _MovedFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _MovedFinder())


def renamed_names(module: str, renamed: dict[str, str]) -> Callable[[str], object]:
    """A module ``__getattr__`` that names the new name of every key of ``renamed``.

    Use as ``__getattr__ = renamed_names(__name__, {"old": "new"})`` in a module whose names
    were renamed or moved (``new`` a name or a full path); other unknown names raise
    ``AttributeError`` as usual.
    """

    def __getattr__(name: str) -> object:
        if name in renamed:
            raise moved_name(module, name, renamed)
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__


def moved_name(module: str, name: str, renamed: dict[str, str]) -> ImportError:
    """The error for ``from module import name`` where ``name`` was renamed (``renamed``)."""
    new = renamed[name]
    return ImportError(
        f"{module}.{name} was renamed {new} in forcesense 0.2.0; use {new} (see CHANGELOG.md)",
        name=name,
    )
