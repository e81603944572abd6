"""Robot logs (CSV) into recordings: mappings, damaged files, clocks, gaps: the log tools' face.

``from forcesense.io.logs import read_log, bundled_mapping``. What reading does is in
:mod:`.read` (layouts, the pipeline), the policy on damaged files in :mod:`.load`, the mapping
format in :mod:`.mapping`. This face re-exports the public names of :mod:`.spec`,
:mod:`.mapping`, :mod:`.stream`, :mod:`.load`, :mod:`.clock`, :mod:`.report`, :mod:`.align` and
:mod:`.read`; :mod:`.textfile` and :mod:`.columns` (splitting a file, finding columns) have
public names for their siblings, imported from their modules. ``load_recording`` (0.1) is now
:func:`read_log`; the old name raises an error that says so.
"""

from __future__ import annotations

from forcesense._moved import renamed_names
from forcesense.io.logs.align import AlignedLog, align_streams
from forcesense.io.logs.clock import ClockOffset, estimate_clock_offset, stream_feature
from forcesense.io.logs.load import load_log
from forcesense.io.logs.mapping import (
    FORMAT,
    VERSION,
    LogMapping,
    bundled_mapping,
    bundled_mappings,
    mapping_from_dict,
    read_mapping_toml,
    resolve_mapping,
)
from forcesense.io.logs.read import read_log
from forcesense.io.logs.report import Gap, LogReport, StreamReport
from forcesense.io.logs.spec import (
    DELIMITERS,
    JOINT_KINDS,
    PLAUSIBLE_MAX_ABS,
    PLAUSIBLE_RATE,
    SIGNAL_KINDS,
    TIME_UNITS,
    WRENCH_KINDS,
    StreamSpec,
)
from forcesense.io.logs.stream import LogStream

__all__ = [
    "AlignedLog",
    "ClockOffset",
    "DELIMITERS",
    "FORMAT",
    "Gap",
    "JOINT_KINDS",
    "LogMapping",
    "LogReport",
    "LogStream",
    "PLAUSIBLE_MAX_ABS",
    "PLAUSIBLE_RATE",
    "SIGNAL_KINDS",
    "StreamReport",
    "StreamSpec",
    "TIME_UNITS",
    "VERSION",
    "WRENCH_KINDS",
    "align_streams",
    "bundled_mapping",
    "bundled_mappings",
    "estimate_clock_offset",
    "load_log",
    "mapping_from_dict",
    "read_log",
    "read_mapping_toml",
    "resolve_mapping",
    "stream_feature",
]


_RENAMED = {"load_recording": "read_log"}

__getattr__ = renamed_names(__name__, _RENAMED)
