"""Small helpers shared by the TOML mapping formats (logs and bags): reading, checking, writing."""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from forcesense.errors import InputError


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The parsed TOML of a mapping file.

    Raises:
        InputError: unreadable file or invalid TOML.
    """
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{p}: cannot read the mapping: {exc.strerror}", field=str(p)) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not valid TOML: {exc}", field=str(p)) from None


def check_header(d: Any, source: str, what: str, keys: set[str], fmt: str, version: int) -> None:
    """Check a mapping's top level: a table, only ``keys``, the ``format`` and ``version``.

    Raises:
        InputError: not a table, unknown keys, another format or an unsupported version.
    """
    from collections.abc import Mapping

    if not isinstance(d, Mapping):
        raise InputError(f"{source}: a {what} is a table of keys", field=source)
    unknown = sorted(set(d) - keys)
    if unknown:
        raise InputError(f"{source}: unknown keys {unknown}; a {what} has {sorted(keys)}",
                         field=source)  # fmt: skip
    if d.get("format", fmt) != fmt:
        raise InputError(f"{source}: format is {d.get('format')!r}, expected {fmt!r}",
                         field="format")  # fmt: skip
    if d.get("version", version) != version:
        raise InputError(f"{source}: version {d.get('version')!r} is not supported (this "
                         f"forcesense reads version {version})", field="version")  # fmt: skip


def choice(value: Any, allowed: Sequence[str], what: str) -> None:
    """Raise InputError unless ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise InputError(f"{what} must be one of {', '.join(allowed)}; got {value!r}", field=what)


def is_int(v: Any) -> bool:
    """An int that is not a bool."""
    return isinstance(v, int) and not isinstance(v, bool)


def is_number(v: Any) -> bool:
    """An int or float that is not a bool."""
    return isinstance(v, int | float) and not isinstance(v, bool)


def toml_key(key: str) -> str:
    """A TOML key, quoted when it is not a bare key."""
    ok = key and all(c.isalnum() or c in "-_" for c in key)
    return key if ok else toml_value(key)


def toml_value(v: Any) -> str:
    """A TOML value for a bool, int, float, str or list of those.

    Raises:
        InputError: NaN or another type.
    """
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            raise InputError(f"cannot write {v} to TOML", field="mapping")
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(v, str):
        esc = v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return '"' + esc.replace("\t", "\\t") + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise InputError(f"cannot write a {type(v).__name__} to TOML", field="mapping")
