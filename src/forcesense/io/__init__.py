"""Edges to the outside world: tables (CSV), robot logs, ROS bags, bundled real datasets.

::

    from forcesense.io import read_bag, read_log, read_table

    rec = read_log("ur5_logs/Movement_No10", "ur5_kkufieta")   # a folder of CSV logs
    rec = read_bag("run.bag", "franka_rostopic")                # a ROS 1 / ROS 2 bag

Sub-packages: :mod:`.logs` (CSV logs: mappings, damaged files, clocks and gaps) and
:mod:`.bags` (ROS bags, read and written); :mod:`.table` for plain tables and
:mod:`.realdata` for the readers of bundled public datasets.
"""

from forcesense.io.bags import BagMapping, bag_topics, load_bag, read_bag, write_bag
from forcesense.io.logs import (
    AlignedLog,
    LogMapping,
    StreamSpec,
    bundled_mapping,
    bundled_mappings,
    load_log,
    load_recording,
    read_mapping_toml,
)
from forcesense.io.table import read_table, write_table

read_log = load_recording

__all__ = [
    "AlignedLog",
    "BagMapping",
    "LogMapping",
    "StreamSpec",
    "bag_topics",
    "bundled_mapping",
    "bundled_mappings",
    "load_bag",
    "load_log",
    "load_recording",
    "read_bag",
    "read_log",
    "read_mapping_toml",
    "read_table",
    "write_bag",
    "write_table",
]
