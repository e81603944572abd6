"""ROS 1 and ROS 2 bags into recordings, and estimates back into bags: the bag tools' face.

``from forcesense.io.bags import read_bag, write_estimates``. What reading does is in
:mod:`.read` (joint names, time sources, several clocks, damaged bags, speed), the mapping
format in :mod:`.mapping`, writing in :mod:`.write`. This face re-exports the public names of
:mod:`.errors`, :mod:`.types`, :mod:`.mapping`, :mod:`.load`, :mod:`.read` and :mod:`.write`;
the reading machinery beneath (:mod:`.source`, :mod:`.mcap`, :mod:`.scan`, :mod:`.decode`,
:mod:`.signals`, :mod:`.backend`) has public names for its siblings, imported from its modules.
"""

from __future__ import annotations

from forcesense.io.bags.errors import (
    BagCorruptError,
    BagDamage,
    BagDamageWarning,
    BagError,
    BagTopicError,
    BagTypeError,
    EmptyTopicError,
    JointNameError,
)
from forcesense.io.bags.load import BagLog, load_bag
from forcesense.io.bags.mapping import (
    FORMAT,
    TIME_SOURCES,
    VERSION,
    BagMapping,
    TopicSpec,
    bag_mapping_from_dict,
    read_bag_mapping_toml,
)
from forcesense.io.bags.read import bag_topics, read_bag
from forcesense.io.bags.types import (
    FRANKA_ERRORS,
    FRANKA_ERRORS_MSG,
    FRANKA_STATE,
    FRANKA_STATE_MSG,
    JOINT_STATE,
    PANDA_JOINTS,
    WRENCH,
    WRENCH_STAMPED,
    normalize_type,
    parse_msgdef,
    typestore,
)
from forcesense.io.bags.write import (
    JointStateTopic,
    WrenchTopic,
    encode_messages,
    time_origin_ns,
    write_bag,
    write_estimates,
    write_recording_bag,
)

__all__ = [
    "BagCorruptError",
    "BagDamage",
    "BagDamageWarning",
    "BagError",
    "BagLog",
    "BagMapping",
    "BagTopicError",
    "BagTypeError",
    "EmptyTopicError",
    "FORMAT",
    "FRANKA_ERRORS",
    "FRANKA_ERRORS_MSG",
    "FRANKA_STATE",
    "FRANKA_STATE_MSG",
    "JOINT_STATE",
    "JointNameError",
    "JointStateTopic",
    "PANDA_JOINTS",
    "TIME_SOURCES",
    "TopicSpec",
    "VERSION",
    "WRENCH",
    "WRENCH_STAMPED",
    "WrenchTopic",
    "bag_mapping_from_dict",
    "bag_topics",
    "encode_messages",
    "load_bag",
    "normalize_type",
    "parse_msgdef",
    "read_bag",
    "read_bag_mapping_toml",
    "time_origin_ns",
    "typestore",
    "write_bag",
    "write_estimates",
    "write_recording_bag",
]
