"""Edges to the outside world: tables (CSV), robot logs, ROS bags, bundled real datasets.

::

    from forcesense.io import read_bag, read_log, read_table

    rec = read_log("Movement_No10/", "ur5_kkufieta")      # a folder of CSV logs, a bundled mapping
    rec = read_log("robot_data.csv", "ur_rtde", robot="ur5")     # one CSV file (UR RTDE)
    rec = read_bag("run.mcap")                   # a ROS 2 bag with one JointState topic
    rec = read_bag("run.bag", "my_bag_mapping.toml")   # a ROS 1 bag, topics named by a mapping
    table = read_table("loads.csv")              # {column: values}

Sub-packages: :mod:`.logs` (CSV logs: mappings, damaged files, clocks and gaps) and
:mod:`.bags` (ROS bags, read and written), each with a face that re-exports its public names;
:mod:`.table` for plain tables, :mod:`.delimited` for the delimiter rule both CSV readers
share, :mod:`.schema` for the checks of the TOML mapping formats, and :mod:`.realdata` for the
readers of bundled public datasets. ``load_recording`` (0.1) is now :func:`read_log`.
"""

from forcesense._moved import renamed_names
from forcesense.io.bags import (
    BagMapping,
    bag_topics,
    load_bag,
    read_bag,
    write_bag,
    write_estimates,
)
from forcesense.io.logs import (
    AlignedLog,
    LogMapping,
    StreamSpec,
    align_streams,
    bundled_mapping,
    bundled_mappings,
    load_log,
    read_log,
    read_mapping_toml,
)
from forcesense.io.table import read_table, write_table

__all__ = [
    "AlignedLog",
    "BagMapping",
    "LogMapping",
    "StreamSpec",
    "align_streams",
    "bag_topics",
    "bundled_mapping",
    "bundled_mappings",
    "load_bag",
    "load_log",
    "read_bag",
    "read_log",
    "read_mapping_toml",
    "read_table",
    "write_bag",
    "write_estimates",
    "write_table",
]

_RENAMED = {"load_recording": "read_log"}

__getattr__ = renamed_names(__name__, _RENAMED)
