"""Live streaming from an ATI Net F/T box (RDT over UDP), and a simulated box to test against.

``NetFTClient`` streams samples (frozen :class:`NetFTSample`, or arrays from ``read(n)``) with
host receive time stamps and loss / reordering / duplicate statistics; the counts per force and
per torque come from the box's ``/netftapi2.xml`` or from the caller. ``SimBox`` serves the same
protocol on the loopback interface from a simulated sensor, with injected faults (settings in
one :class:`SimStreamConfig`), for tests, benchmarks and the ``forcesense netft-sim`` command.
"""

from forcesense.ftsensor.netft.client import NetFTBatch, NetFTClient, NetFTSample
from forcesense.ftsensor.netft.config import (
    NetFTConfig,
    config_from_counts,
    fetch_netft_config,
    parse_netft_xml,
    resolve_config,
)
from forcesense.ftsensor.netft.protocol import (
    CMD_BIAS,
    CMD_START,
    CMD_STOP,
    RDT_PORT,
    RdtRecord,
    pack_record,
    pack_request,
    sequence_delta,
    unpack_record,
    unpack_request,
)
from forcesense.ftsensor.netft.simbox import SimBox
from forcesense.ftsensor.netft.simsensor import SimulatedSensor, deterministic_counts
from forcesense.ftsensor.netft.simstream import SIM_STATUS, SimBoxLog, SimStreamConfig
from forcesense.ftsensor.netft.tracker import NetFTStats, SequenceTracker

__all__ = [
    "CMD_BIAS",
    "CMD_START",
    "CMD_STOP",
    "RDT_PORT",
    "SIM_STATUS",
    "NetFTBatch",
    "NetFTClient",
    "NetFTConfig",
    "NetFTSample",
    "NetFTStats",
    "RdtRecord",
    "SequenceTracker",
    "SimBox",
    "SimBoxLog",
    "SimStreamConfig",
    "SimulatedSensor",
    "config_from_counts",
    "deterministic_counts",
    "fetch_netft_config",
    "pack_record",
    "pack_request",
    "parse_netft_xml",
    "resolve_config",
    "sequence_delta",
    "unpack_record",
    "unpack_request",
]
