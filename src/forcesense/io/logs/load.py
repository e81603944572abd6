"""Robot logs (CSV) into recordings: mappings, damaged-file policy, clocks and gaps.

Robots and data loggers write CSV in two shapes: one file per signal without a header (a time
column, then one value per joint or wrench axis, as in the UR5 dataset of K. Kufieta), or one
file with a header row naming every column (libfranka's ``logToCSV``, UR's RTDE recorders,
KUKA FRI loggers). A :class:`LogMapping` says which file and which columns are what:

* a :class:`StreamSpec` per signal: the file (or a glob pattern), the time column (an index or
  a header name; a nanosecond column may be added to it), the value columns (indices, names,
  or a name pattern such as ``actual_q_{i}`` with an optional prefix, ``"*"`` for any), the
  signal kind (``q``, ``dq``, ``ddq``, ``current``, ``tau``, ``tau_cmd``, ``wrench``,
  ``tcp_wrench``, ``tau_ext_ref`` or ``other``), units converted to SI here, at the edge, what
  the columns mean (``description``), and the stream's clock: a constant offset [s] and/or a
  file holding the stream's start time (e.g. Unix time);
* the reference stream, whose clock and time base the others are aligned to, and the joint
  names of the joint-space columns.

:func:`load_log` reads a log folder, or a single log file, into :class:`LogStream` objects
(values in SI, time stamps on the reference clock); :func:`align_streams` interpolates streams
(from one or several logs) onto one time base, with clock offsets given, from start-time
files, or estimated by cross-correlation of a shared signal (:func:`estimate_clock_offset`),
and reports gaps; :attr:`AlignedLog.report` is the structured :class:`LogReport`;
:meth:`AlignedLog.to_recording` builds the :class:`~forcesense.recording.Recording` the
estimators consume. :func:`load_recording` does all three. :func:`read_mapping_toml` reads a
mapping from a TOML file (format below), :meth:`LogMapping.to_toml` writes one, and
:func:`bundled_mapping` loads the mappings shipped with forcesense (:func:`bundled_mappings`
lists them): ``ur5_kkufieta``, ``ur_rtde``, ``franka_logtocsv``, ``franka_rostopic``,
``franka_generic``, ``kuka_fri`` (``docs/io.md`` gives each layout's source).

Damaged files, and the policy for each case (never a silent wrong number):

* **a cut-off last line** (the logger was stopped mid-write): a last line without a final
  newline is dropped even when it parses, since its last number may be cut; reported as
  ``truncated_last_line``;
* **a damaged end** (lines that do not parse, from some line to the end of the file: a crash,
  a full disk, NUL bytes): the readable part before it is read, and the line where it broke
  is reported as ``truncated_at_line``;
* **malformed lines inside the file** (wrong field count, non-numbers, undecodable bytes) are
  errors naming the line; ``max_bad_fraction`` lets a stream drop (and report) a few;
* **missing files or columns** are errors listing what the folder or the header has (an
  optional stream, ``required = false``, is skipped);
* **NaN/Inf cells** in a stream's columns are errors naming the line and column, or with
  ``nan = "drop"`` the rows are dropped, reported, and become gaps in alignment (never
  interpolated across); cells of columns no stream reads are not looked at;
* **non-monotonic time stamps** are errors naming the line; **duplicated stamps** too, or
  with ``duplicates = "drop"`` a repeated row (same stamp, same values: a recorder that wrote
  one state twice) is dropped and reported; different values at one stamp always raise;
* **repeated values** (a new stamp, the previous row's values) are kept and counted
  (``repeats = "keep"``): a sensor that logs at a fixed rate repeats its output while the
  load does not change; ``repeats = "drop"`` keeps the first row of each run;
* **mixed units**: values implausible for the declared unit (|q| beyond 4π rad, currents
  beyond 200 A, ...: :data:`PLAUSIBLE_MAX_ABS`) and sample rates implausible for the declared
  ``time_unit`` (:data:`PLAUSIBLE_RATE`) are errors that say which unit is probably meant;
* **files of one log with different row counts**: every stream keeps its own samples; they
  are joined on time by interpolation, never by row index.

Time on the common clock: ``t = t_file · time_factor (+ nsec · 1e-9) + start_offset +
clock_offset``, where ``start_offset = start(stream) − start(reference)`` when both have a
start-time file, else 0.

Mapping format (TOML, ``format = "forcesense-log-mapping"``, ``version = 1``)::

    format = "forcesense-log-mapping"
    version = 1
    name = "my_robot"
    robot = "ur5"                                  # optional: the bundled robot's name
    joint_names = ["j1", "j2", "j3", "j4", "j5", "j6"]
    reference = "q"                                # the stream whose clock and stamps lead

    [defaults]                                     # optional: inherited by every stream
    file = "run.csv"                               # one file for every stream
    delimiter = ","                                # , ; tab, " " (blanks) or "auto"
    time_column = "timestamp"                      # an index, a name, or candidate names
    time_unit = "s"                                # s, ms, us, ns

    [streams.q]
    kind = "q"
    pattern = "actual_q_{i}"                       # {i} counts from 0, {j} from 1
    unit = "rad"                                   # q, dq, ddq: angle (per s, per s²)
    description = "measured joint positions"

    [streams.ft]
    file = "ft_*.csv"                              # another file: its own clock
    header = false
    time_column = 0
    columns = [1, 2, 3, 4, 5, 6]                   # indices, or names ["Fx", "Fy", ...]
    kind = "wrench"
    force_unit = "N"                               # wrench kinds: force and torque units
    torque_unit = "N-m"
    frame = "ft_sensor"
    start_time_file = "ft_start_time.csv"          # optional: this clock's start [s]
    clock_offset = 0.0                             # [s], added after the start-time offset
    required = false                               # a missing file is skipped, not an error

Other stream keys: ``column_prefix`` (prepended to names and patterns; ``"*"``: any, as long
as one matches), ``time_nsec_column``, ``scale`` (a number or one per column, multiplied
after the unit factor), ``interpolation`` (``linear``, ``nearest`` or ``previous``),
``repeats``, ``duplicates``, ``nan``, ``max_bad_fraction``, ``max_abs``. Unknown keys are
errors, so a typo does not silently leave a default in place.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

from forcesense.io.logs.align import (
    AlignedLog,
    ClockOffset,
    Gap,
    LogReport,
    StreamReport,
    align_streams,
    estimate_clock_offset,
    stream_feature,
)
from forcesense.io.logs.mapping import (
    FORMAT,
    PLAUSIBLE_MAX_ABS,
    PLAUSIBLE_RATE,
    SIGNAL_KINDS,
    VERSION,
    LogMapping,
    StreamSpec,
    bundled_mapping,
    bundled_mappings,
    mapping_from_dict,
    read_mapping_toml,
    resolve_mapping,
)
from forcesense.io.logs.read import LogStream, load_log
from forcesense.recording import Recording

__all__ = [
    "FORMAT",
    "PLAUSIBLE_MAX_ABS",
    "PLAUSIBLE_RATE",
    "SIGNAL_KINDS",
    "VERSION",
    "AlignedLog",
    "ClockOffset",
    "Gap",
    "LogMapping",
    "LogReport",
    "LogStream",
    "StreamReport",
    "StreamSpec",
    "align_streams",
    "bundled_mapping",
    "bundled_mappings",
    "estimate_clock_offset",
    "load_log",
    "load_recording",
    "mapping_from_dict",
    "read_mapping_toml",
    "resolve_mapping",
    "stream_feature",
]


def load_recording(
    path: str | os.PathLike[str],
    mapping: LogMapping | str | os.PathLike[str],
    *,
    robot: str | None = None,
    streams: Sequence[str] | None = None,
    dq_from_q: bool | None = None,
    metadata: Mapping[str, Any] | None = None,
    **align: Any,
) -> Recording:
    """Read a log into a :class:`Recording`, aligned on the mapping's reference stream.

    :func:`load_log`, then :func:`align_streams` onto the reference stream's stamps, then
    :meth:`AlignedLog.to_recording`.

    Args:
        path: the log file (single-file layouts) or folder.
        mapping: a :class:`LogMapping`, a bundled mapping's name (``"ur_rtde"``) or the path
            of a TOML mapping file.
        robot: the robot's name (default: the mapping's).
        streams: the streams to read (default all).
        dq_from_q: differentiate q when there is no dq stream; default: when the mapping
            declares none (KUKA FRI logs have no velocities), recorded in the metadata.
        metadata: extra metadata for the recording.
        **align: keyword arguments of :func:`align_streams` (``offsets``, ``gap_factor``,
            ...).

    Raises:
        RecordingError, InputError: see :func:`load_log`, :func:`align_streams` and
            :meth:`AlignedLog.to_recording`.
    """
    m = resolve_mapping(mapping)
    s = load_log(path, m, streams=streams)
    aligned = align_streams(s, reference=m.reference, **align)
    if dq_from_q is None:
        dq_from_q = not any(spec.kind == "dq" for spec in m.streams)
    return aligned.to_recording(
        m.joint_names,
        robot=m.robot if robot is None else robot,
        dq_from_q=dq_from_q,
        metadata={"mapping": m.name, "source": os.fspath(path), **dict(metadata or {})},
    )
