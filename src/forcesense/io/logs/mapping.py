"""Log mappings: which file and which columns of a robot log are which signal, in which unit.

The types and the TOML format of :mod:`forcesense.io.logs.load` (whose docstring describes the
format); reading is in :mod:`forcesense.io.logs.read`, alignment in :mod:`forcesense.io.logs.align`.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from importlib.resources import files as _resource_files
from pathlib import Path
from typing import Any

import numpy as np

from forcesense._validate import FloatArray
from forcesense.errors import InputError, ShapeError, UnitError
from forcesense.io.schema import check_header, read_toml
from forcesense.io.schema import choice as _choice
from forcesense.io.schema import is_int as _is_int
from forcesense.io.schema import is_number as _is_number
from forcesense.io.schema import toml_key as _toml_key
from forcesense.io.schema import toml_value as _toml_value
from forcesense.units import angle_factor, force_factor, torque_factor

__all__ = [
    "FORMAT",
    "PLAUSIBLE_MAX_ABS",
    "PLAUSIBLE_RATE",
    "SIGNAL_KINDS",
    "VERSION",
    "LogMapping",
    "StreamSpec",
    "bundled_mapping",
    "bundled_mappings",
    "mapping_from_dict",
    "read_mapping_toml",
    "resolve_mapping",
]

FORMAT = "forcesense-log-mapping"
VERSION = 1
#: The signal kinds a stream may have. ``q``, ``dq``, ``ddq``, ``current``, ``tau``,
#: ``tau_cmd`` and ``wrench`` map onto the :class:`~forcesense.recording.Recording` field of
#: that name (``wrench`` onto ``Recording.wrench``); ``tcp_wrench`` (the controller's own
#: estimate of the wrench at the tool) and ``tau_ext_ref`` (the controller's own estimate of
#: the external joint torques) are references to compare estimates with; ``other`` is read and
#: aligned but has no unit table (use ``scale``).
SIGNAL_KINDS = (
    "q", "dq", "ddq", "current", "tau", "tau_cmd", "wrench", "tcp_wrench", "tau_ext_ref", "other",
)  # fmt: skip
JOINT_KINDS = ("q", "dq", "ddq", "current", "tau", "tau_cmd", "tau_ext_ref")
WRENCH_KINDS = ("wrench", "tcp_wrench")
#: Largest plausible |value| per kind, in SI (rad, rad/s, rad/s², A, N·m; wrenches: N and N·m).
#: A value beyond it means a wrong unit (degrees read as radians, mA as A, mN·m as N·m) far
#: more often than a real reading; :func:`~forcesense.io.logs.read.load_log` refuses it, naming
#: the line. A stream's ``max_abs`` overrides the bound. These catch gross unit mistakes (a
#: factor of 57 or 1000), not subtle ones.
PLAUSIBLE_MAX_ABS: dict[str, float | tuple[float, float]] = {
    "q": 4 * math.pi,
    "dq": 25.0,
    "ddq": 500.0,
    "current": 200.0,
    "tau": 5000.0,
    "tau_cmd": 5000.0,
    "tau_ext_ref": 5000.0,
    "wrench": (1e5, 1e4),
    "tcp_wrench": (1e5, 1e4),
}
#: Plausible sample rates [Hz] of a robot or sensor log (not checked for kind ``other``): a
#: median interval outside means a wrong ``time_unit`` (milliseconds read as seconds, ...).
PLAUSIBLE_RATE = (2.0, 1e5)
_INTERPOLATIONS = ("linear", "nearest", "previous")
_REPEATS = ("keep", "drop")
_DUPLICATES = ("error", "drop")
_NAN = ("error", "drop")
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}
_CURRENT_UNITS = {"a": 1.0, "ma": 1e-3}
DELIMITERS = (",", ";", "\t", " ", "auto")

ColumnRef = int | str


# ------------------------------------------------------------------------------ the mapping
@dataclass(frozen=True)
class StreamSpec:
    """Where one signal lives and how to read it (see :mod:`forcesense.io.logs.load`).

    Attributes:
        name: the stream's key (``"q"``, ``"ft"``, ...), unique within a mapping.
        file: file name or glob pattern relative to the log folder (exactly one match).
        kind: one of :data:`SIGNAL_KINDS`.
        time_column: the time column: an index, a header name, or several candidate names
            (the first the header has is used).
        time_nsec_column: a second column of nanoseconds added to the time column (ROS and
            KUKA FRI stamps split into seconds and nanoseconds), or None.
        columns: the value columns: indices, or header names; None for every column but the
            time column(s) (or the columns ``pattern`` names).
        pattern: header names by index instead of a list: ``"actual_q_{i}"`` (``{i}`` counts
            from 0) or ``"mp{j}"`` (``{j}`` from 1); several patterns are alternatives tried in
            order. A joint kind takes one column per joint, a wrench kind 6 (or 3, forces
            only), ``other`` every consecutive index found.
        column_prefix: prepended to the names of ``columns`` and ``pattern``; ``"*"`` accepts
            any prefix that is empty or ends in a non-alphanumeric character (``state.``,
            ``field.``, ``robot1_``), as long as exactly one matches.
        header: the file's first line (after ``#`` comment lines) names the columns; implied
            by column names.
        unit: unit of the values for the joint kinds (``rad``/``deg`` for q, dq, ddq per s^k;
            ``A``/``mA`` for current; torque units for tau, tau_cmd, tau_ext_ref); None for SI.
        force_unit: force unit of a wrench kind's first three columns; None for N.
        torque_unit: torque unit of a wrench kind's last three columns; None for N·m.
        scale: extra factor (or one per column) applied after the unit factor [-].
        time_unit: unit of the time column (``s``, ``ms``, ``us``, ``ns``).
        clock_offset: constant added to the stream's time stamps [s] (after any start-time
            offset), to bring them onto the reference clock.
        start_time_file: file whose first value is this clock's start time [s] (for example
            Unix time), or None. With one here and one on the reference stream, the stream's
            stamps are shifted by ``start(stream) − start(reference)``.
        delimiter: the field separator: ``,``, ``;``, a tab, a space (runs of blanks) or
            ``auto`` (sniffed from the first line).
        required: a missing file or missing columns are an error (True) or the stream is
            skipped (False).
        repeats: ``"keep"`` or ``"drop"`` rows whose values equal the previous row's.
        duplicates: rows whose time stamp equals the previous row's: ``"error"``, or
            ``"drop"`` them when their values are the previous row's too (a logger that wrote
            the same state twice; reported); different values at one stamp always raise.
        nan: NaN/Inf cells in the stream's columns: ``"error"`` (naming the line), or
            ``"drop"`` the row (reported, and a gap in alignment: never interpolated across).
        interpolation: ``"linear"``, ``"nearest"`` or ``"previous"`` (zero-order hold) when
            aligned onto another time base.
        frame: the frame wrench values are expressed in (documentation, and ``ft_frame``).
        max_bad_fraction: fraction of malformed lines that may be dropped (and reported)
            instead of raising [-]; a run of malformed lines at the end of the file is cut
            off and reported regardless (the readable part is read).
        max_abs: largest plausible |value| in SI (None: :data:`PLAUSIBLE_MAX_ABS` of the
            kind; ``inf`` turns the check off).
        description: what the columns mean (documentation).
    """

    name: str
    file: str
    kind: str
    time_column: int | str | tuple[str, ...] = 0
    time_nsec_column: int | str | None = None
    columns: tuple[int, ...] | tuple[str, ...] | None = None
    pattern: tuple[str, ...] | str | None = None
    column_prefix: str = ""
    header: bool = False
    unit: str | None = None
    force_unit: str | None = None
    torque_unit: str | None = None
    scale: float | tuple[float, ...] = 1.0
    time_unit: str = "s"
    clock_offset: float = 0.0
    start_time_file: str | None = None
    delimiter: str = ","
    required: bool = True
    repeats: str = "keep"
    duplicates: str = "error"
    nan: str = "error"
    interpolation: str = "linear"
    frame: str | None = None
    max_bad_fraction: float = 0.0
    max_abs: float | None = None
    description: str = ""

    def __post_init__(self) -> None:
        where = f"stream {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise InputError("a stream needs a non-empty name", field="name")
        if not isinstance(self.file, str) or not self.file:
            raise InputError(f"{where} needs a file name or pattern", field="file")
        _choice(self.kind, SIGNAL_KINDS, f"{where}: kind")
        _choice(self.repeats, _REPEATS, f"{where}: repeats")
        _choice(self.duplicates, _DUPLICATES, f"{where}: duplicates")
        _choice(self.nan, _NAN, f"{where}: nan")
        _choice(self.interpolation, _INTERPOLATIONS, f"{where}: interpolation")
        _choice(self.time_unit, tuple(TIME_UNITS), f"{where}: time_unit")
        _choice(self.delimiter, DELIMITERS, f"{where}: delimiter")
        named = self._check_columns(where)
        if named and not self.header:
            object.__setattr__(self, "header", True)
        if not isinstance(self.scale, int | float):
            object.__setattr__(self, "scale", tuple(float(s) for s in self.scale))
        if not math.isfinite(float(self.clock_offset)):
            raise InputError(f"{where}: clock_offset must be finite [s]", field="clock_offset")
        if not 0.0 <= float(self.max_bad_fraction) < 1.0:
            raise InputError(
                f"{where}: max_bad_fraction must lie in [0, 1)", field="max_bad_fraction"
            )
        if self.max_abs is not None and not float(self.max_abs) > 0:
            raise InputError(f"{where}: max_abs must be positive (SI)", field="max_abs")
        if self.kind in WRENCH_KINDS and self.unit is not None:
            raise InputError(
                f"{where}: a {self.kind} stream takes force_unit and torque_unit, not unit",
                field="unit",
            )
        if self.kind not in WRENCH_KINDS and (self.force_unit or self.torque_unit):
            raise InputError(
                f"{where}: force_unit/torque_unit apply to wrench streams only", field="unit"
            )
        self.unit_factors()  # unknown units fail here, with the accepted names

    def _check_columns(self, where: str) -> bool:
        """Validate and normalize the column keys; True when a header is needed."""
        named = False
        tc = self.time_column
        if isinstance(tc, list | tuple):
            if not tc or not all(isinstance(c, str) and c for c in tc):
                raise InputError(
                    f"{where}: time_column candidates must be non-empty names",
                    field="time_column",
                )
            object.__setattr__(self, "time_column", tuple(tc))
            named = True
        elif isinstance(tc, str):
            if not tc:
                raise InputError(f"{where}: time_column is an empty name", field="time_column")
            named = True
        elif not _is_int(tc) or tc < 0:
            raise InputError(
                f"{where}: time_column must be an index ≥ 0 or a column name",
                field="time_column",
            )
        ns = self.time_nsec_column
        if ns is not None:
            if isinstance(ns, str):
                named = named or bool(ns)
            elif not _is_int(ns) or ns < 0:
                raise InputError(
                    f"{where}: time_nsec_column must be an index ≥ 0 or a column name",
                    field="time_nsec_column",
                )
        if self.columns is not None and self.pattern is not None:
            raise InputError(f"{where}: give columns or pattern, not both", field="columns")
        if self.columns is not None:
            cols = tuple(self.columns)
            ints = all(isinstance(c, int) and _is_int(c) and c >= 0 for c in cols)
            names = all(isinstance(c, str) and c for c in cols)
            if not cols or not (ints or names):
                raise InputError(
                    f"{where}: columns must be a non-empty list of indices ≥ 0 or of names",
                    field="columns",
                )
            if len(set(cols)) != len(cols) or (ints and tc in cols):
                raise InputError(
                    f"{where}: columns {list(cols)} repeat a column or include the time "
                    f"column {tc!r}",
                    field="columns",
                )
            object.__setattr__(self, "columns", cols)
            named = named or names
        if self.pattern is not None:
            pats = (self.pattern,) if isinstance(self.pattern, str) else tuple(self.pattern)
            for p in pats:
                if not isinstance(p, str) or (p.count("{i}") + p.count("{j}")) != 1:
                    raise InputError(
                        f"{where}: a pattern holds exactly one {{i}} (index from 0) or {{j}} "
                        f"(from 1), e.g. 'actual_q_{{i}}'; got {p!r}",
                        field="pattern",
                    )
            if not pats:
                raise InputError(f"{where}: pattern is empty", field="pattern")
            object.__setattr__(self, "pattern", pats)
            named = True
        if not isinstance(self.column_prefix, str):
            raise InputError(f"{where}: column_prefix must be a string", field="column_prefix")
        if self.column_prefix and not named:
            raise InputError(
                f"{where}: column_prefix applies to named columns or a pattern",
                field="column_prefix",
            )
        return named

    def unit_factors(self, n_values: int | None = None) -> FloatArray:
        """SI factor per value column: the unit's factor times ``scale``, (n_values,).

        With ``n_values`` None only the units are checked and one factor is returned.

        Raises:
            UnitError: an unknown unit. ShapeError: a wrench stream without 3 or 6 values,
                or a per-column scale of the wrong length. InputError: a zero scale.
        """
        where = f"stream {self.name!r}"
        if self.kind in WRENCH_KINDS:
            f = force_factor(self.force_unit or "N", field=f"{where}: force_unit")
            m = torque_factor(self.torque_unit or "N-m", field=f"{where}: torque_unit")
            if n_values is not None and n_values not in (3, 6):
                raise ShapeError(
                    f"{where}: a {self.kind} stream has 3 (forces) or 6 values per row, "
                    f"got {n_values}",
                    field=self.name,
                )
            base = np.array([f, f, f, m, m, m][: n_values or 1])
        else:
            base = np.full(n_values or 1, self._unit_factor(where))
        scale = np.asarray(self.scale, dtype=float)
        if scale.ndim == 1 and n_values is not None and len(scale) != n_values:
            raise ShapeError(
                f"{where}: scale has {len(scale)} values for {n_values} columns", field="scale"
            )
        if not np.all(np.isfinite(scale)) or np.any(scale == 0):
            raise InputError(f"{where}: scale must be finite and non-zero", field="scale")
        return np.asarray(base * scale if n_values is not None else base, dtype=float)

    def _unit_factor(self, where: str) -> float:
        if self.unit is None:
            return 1.0
        if self.kind in ("q", "dq", "ddq"):
            return angle_factor(self.unit, field=f"{where}: unit")
        if self.kind in ("tau", "tau_cmd", "tau_ext_ref"):
            return torque_factor(self.unit, field=f"{where}: unit")
        if self.kind == "current":
            key = self.unit.strip().lower()
            if key not in _CURRENT_UNITS:
                raise UnitError(self.unit, ("A", "mA"), field=f"{where}: unit")
            return _CURRENT_UNITS[key]
        raise InputError(
            f"{where}: kind 'other' has no unit table; give a plain scale instead", field="unit"
        )

    def plausible_max_abs(self, n_values: int) -> FloatArray | None:
        """(n_values,) the largest plausible |value| per column in SI, or None (no check)."""
        if self.max_abs is not None:
            return np.full(n_values, float(self.max_abs))
        bound = PLAUSIBLE_MAX_ABS.get(self.kind)
        if bound is None:
            return None
        if isinstance(bound, tuple):
            return np.array([bound[0]] * 3 + [bound[1]] * 3)[:n_values]
        return np.full(n_values, bound)

    def unit_label(self) -> str:
        """The declared unit(s), for messages (``"rad"``, ``"N, N-m"``, ``"SI"``)."""
        if self.kind in WRENCH_KINDS:
            return f"{self.force_unit or 'N'}, {self.torque_unit or 'N-m'}"
        return self.unit or "SI"


@dataclass(frozen=True)
class LogMapping:
    """Which file and columns of a log are which signal (see :mod:`forcesense.io.logs.load`).

    Attributes:
        streams: the streams, unique names.
        reference: the stream whose clock and time stamps the others are aligned to.
        joint_names: names of the joint columns (the joint kinds need one value per joint).
        robot: the robot's name (e.g. a bundled robot for :func:`~forcesense.robot.load_robot`).
        name: the mapping's name. description: free text.
        metadata: free-form provenance (layout source, licence, notes on frames and signs).
    """

    streams: tuple[StreamSpec, ...]
    reference: str
    joint_names: tuple[str, ...] = ()
    robot: str = ""
    name: str = ""
    description: str = ""
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "streams", tuple(self.streams))
        object.__setattr__(self, "joint_names", tuple(str(j) for j in self.joint_names))
        names = [s.name for s in self.streams]
        if not names:
            raise InputError("a log mapping needs at least one stream", field="streams")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(f"stream names must be unique; repeated: {dup}", field="streams")
        if self.reference not in names:
            raise InputError(
                f"reference {self.reference!r} is not a stream (streams: {names})",
                field="reference",
            )
        if not self.stream(self.reference).required:
            raise InputError(
                f"the reference stream {self.reference!r} must be required", field="reference"
            )
        joint = [s.name for s in self.streams if s.kind in JOINT_KINDS]
        if joint and not self.joint_names:
            raise InputError(
                f"streams {joint} are joint signals: give joint_names", field="joint_names"
            )
        object.__setattr__(self, "metadata", dict(self.metadata))

    @property
    def names(self) -> tuple[str, ...]:
        """The stream names, in mapping order."""
        return tuple(s.name for s in self.streams)

    @property
    def single_file(self) -> str | None:
        """The file (pattern) every stream reads, when they all read one; else None."""
        files = {s.file for s in self.streams}
        return files.pop() if len(files) == 1 else None

    def stream(self, name: str) -> StreamSpec:
        """The spec of stream ``name``."""
        for s in self.streams:
            if s.name == name:
                return s
        raise InputError(f"no stream {name!r} in the mapping (it has {list(self.names)})")

    def with_streams(self, **changes: Any) -> LogMapping:
        """A copy whose every stream has the given :class:`StreamSpec` fields changed.

        For example ``m.with_streams(column_prefix="robot1_", time_unit="ms")``. Change one
        stream with :func:`dataclasses.replace` on :attr:`streams`, the joint names with
        ``dataclasses.replace(m, joint_names=...)``.

        Raises:
            InputError: an unknown field or an invalid value.
        """
        bad = sorted(set(changes) - _STREAM_KEYS)
        if bad:
            raise InputError(f"unknown stream fields {bad}; a stream has {sorted(_STREAM_KEYS)}")
        return replace(self, streams=tuple(replace(s, **changes) for s in self.streams))

    def to_dict(self) -> dict[str, Any]:
        """The mapping as the dict :func:`mapping_from_dict` reads (defaults left out)."""
        defaults = StreamSpec("x", "x", "other")
        streams: dict[str, Any] = {}
        for s in self.streams:
            d: dict[str, Any] = {}
            for f in fields(StreamSpec):
                if f.name == "name":
                    continue
                val = getattr(s, f.name)
                if f.name in ("file", "kind") or val != getattr(defaults, f.name):
                    d[f.name] = list(val) if isinstance(val, tuple) else val
            streams[s.name] = d
        out: dict[str, Any] = {"format": FORMAT, "version": VERSION}
        for key in ("name", "description", "robot"):
            if getattr(self, key):
                out[key] = getattr(self, key)
        if self.joint_names:
            out["joint_names"] = list(self.joint_names)
        out["reference"] = self.reference
        if self.metadata:
            out["metadata"] = dict(self.metadata)
        out["streams"] = streams
        return out

    def to_toml(self) -> str:
        """The mapping as TOML text (round-trips through :func:`read_mapping_toml`)."""
        d = self.to_dict()
        lines = [
            f"{k} = {_toml_value(v)}" for k, v in d.items() if k not in ("streams", "metadata")
        ]
        if "metadata" in d:
            lines += ["", "[metadata]"] + [
                f"{_toml_key(k)} = {_toml_value(v)}" for k, v in d["metadata"].items()
            ]
        for name, s in d["streams"].items():
            lines += ["", f"[streams.{_toml_key(name)}]"]
            lines += [f"{k} = {_toml_value(v)}" for k, v in s.items()]
        return "\n".join(lines) + "\n"


_TOP_KEYS = {
    "format", "version", "name", "description", "robot", "joint_names", "reference",
    "defaults", "streams", "metadata",
}  # fmt: skip
_STREAM_KEYS = {f.name for f in fields(StreamSpec)} - {"name"}


def mapping_from_dict(d: Mapping[str, Any], *, source: str = "mapping") -> LogMapping:
    """Build a :class:`LogMapping` from the dict form of the TOML format.

    Raises:
        InputError: wrong format or version, unknown keys, wrong types, bad values.
    """
    check_header(d, source, "log mapping", _TOP_KEYS, FORMAT, VERSION)
    defaults = d.get("defaults", {})
    streams = d.get("streams")
    if not isinstance(defaults, Mapping) or not isinstance(streams, Mapping) or not streams:
        raise InputError(
            f"{source}: give a [streams.<name>] table per stream (and [defaults] as a table)",
            field="streams",
        )
    bad = sorted(set(defaults) - _STREAM_KEYS)
    if bad:
        raise InputError(f"{source}: unknown keys in [defaults]: {bad}", field="defaults")
    specs = []
    for name, raw in streams.items():
        if not isinstance(raw, Mapping):
            raise InputError(f"{source}: streams.{name} must be a table", field=str(name))
        bad = sorted(set(raw) - _STREAM_KEYS)
        if bad:
            raise InputError(
                f"{source}: unknown keys in [streams.{name}]: {bad}; a stream has "
                f"{sorted(_STREAM_KEYS)}",
                field=str(name),
            )
        kw = {**defaults, **raw}
        for key in ("file", "kind"):
            if key not in kw:
                raise InputError(f"{source}: [streams.{name}] needs {key!r}", field=str(name))
        specs.append(_spec_from(str(name), kw))
    return LogMapping(
        tuple(specs),
        reference=str(d.get("reference", specs[0].name)),
        joint_names=tuple(d.get("joint_names", ())),
        robot=str(d.get("robot", "")),
        name=str(d.get("name", "")),
        description=str(d.get("description", "")),
        metadata=dict(d.get("metadata", {})),
    )


_STR_KEYS = ("file", "kind", "unit", "force_unit", "torque_unit", "time_unit",
             "start_time_file", "delimiter", "repeats", "interpolation", "frame",
             "column_prefix", "duplicates", "nan", "description")  # fmt: skip


def _spec_from(name: str, kw: dict[str, Any]) -> StreamSpec:
    def fail(key: str, want: str) -> InputError:
        return InputError(f"[streams.{name}] {key} must be {want}, got {kw[key]!r}", field=key)

    for key in _STR_KEYS:
        if key in kw and not isinstance(kw[key], str):
            raise fail(key, "a string")
    for key in ("required", "header"):
        if key in kw and not isinstance(kw[key], bool):
            raise fail(key, "true or false")
    if "time_column" in kw:
        tc = kw["time_column"]
        if isinstance(tc, list):
            if not all(isinstance(c, str) for c in tc):
                raise fail("time_column", "an index, a name or a list of names")
            kw["time_column"] = tuple(tc)
        elif not (_is_int(tc) or isinstance(tc, str)):
            raise fail("time_column", "an index, a name or a list of names")
    if "time_nsec_column" in kw and not (
        _is_int(kw["time_nsec_column"]) or isinstance(kw["time_nsec_column"], str)
    ):
        raise fail("time_nsec_column", "an index or a name")
    for key in ("clock_offset", "max_bad_fraction", "max_abs"):
        if key in kw:
            if not _is_number(kw[key]):
                raise fail(key, "a number")
            kw[key] = float(kw[key])
    if "columns" in kw:
        cols = kw["columns"]
        if not isinstance(cols, list | tuple) or not (
            all(_is_int(c) for c in cols) or all(isinstance(c, str) for c in cols)
        ):
            raise fail("columns", "a list of integers or a list of names")
        kw["columns"] = tuple(cols)
    if "pattern" in kw:
        pat = kw["pattern"]
        if isinstance(pat, str):
            kw["pattern"] = (pat,)
        elif isinstance(pat, list | tuple) and all(isinstance(p, str) for p in pat):
            kw["pattern"] = tuple(pat)
        else:
            raise fail("pattern", "a string or a list of strings")
    if "scale" in kw:
        sc = kw["scale"]
        if _is_number(sc):
            kw["scale"] = float(sc)
        elif isinstance(sc, list | tuple) and sc and all(_is_number(x) for x in sc):
            kw["scale"] = tuple(float(x) for x in sc)
        else:
            raise fail("scale", "a number or a list of numbers")
    return StreamSpec(name=name, **kw)


def read_mapping_toml(path: str | os.PathLike[str]) -> LogMapping:
    """Read a log mapping from a TOML file (format: see :mod:`forcesense.io.logs.load`).

    Raises:
        InputError: unreadable file, invalid TOML, or an invalid mapping (names the key).
    """
    p = Path(path)
    data = read_toml(p)
    return mapping_from_dict(data, source=str(p))


def _mapping_folder() -> Any:
    return _resource_files("forcesense.io").joinpath("mappings")


def bundled_mappings() -> dict[str, str]:
    """``{name: description}`` of the mappings shipped with forcesense."""
    out = {}
    for p in sorted(_mapping_folder().iterdir(), key=lambda p: p.name):
        if p.name.endswith(".toml"):
            data = tomllib.loads(p.read_text(encoding="utf-8"))
            out[p.name.removesuffix(".toml")] = str(data.get("description", ""))
    return out


def bundled_mapping(name: str) -> LogMapping:
    """A mapping shipped with forcesense, e.g. ``"ur5_kkufieta"`` or ``"ur_rtde"``.

    :func:`bundled_mappings` lists them with their descriptions.

    Raises:
        InputError: no such mapping (the message lists the bundled ones).
    """
    folder = _mapping_folder()
    have = sorted(
        p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml")
    )
    if name not in have:
        raise InputError(f"no bundled log mapping {name!r}; bundled: {have}", field="name")
    text = folder.joinpath(f"{name}.toml").read_text(encoding="utf-8")
    return mapping_from_dict(tomllib.loads(text), source=f"bundled mapping {name}")


def resolve_mapping(mapping: LogMapping | str | os.PathLike[str]) -> LogMapping:
    """A :class:`LogMapping` from itself, a bundled mapping's name or a TOML file's path.

    Raises:
        InputError: neither a bundled name nor a readable mapping file.
    """
    if isinstance(mapping, LogMapping):
        return mapping
    text = os.fspath(mapping)
    if text.endswith(".toml") or os.sep in text or Path(text).is_file():
        return read_mapping_toml(text)
    return bundled_mapping(text)
