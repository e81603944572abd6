"""The records a simulated Net F/T box streams: counts, pacing and injected faults.

:class:`SimStreamConfig` holds the stream's settings (one place for their defaults and checks),
:class:`RecordSource` what the box sends; :class:`~forcesense.ftsensor.netft.simbox.SimBox`
adds the sockets and threads. Faults are injected per record, from a seeded generator, never on
the first or the last record of a stream (so that a client sees both ends of it): with
probability ``drop`` a record is not sent, with ``duplicate`` it is sent twice in a row, with
``reorder`` it is held back and sent right after the next record (which gets no fault itself).
``garbage`` sends a datagram of a wrong length before a record.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from forcesense._validate import positive
from forcesense.errors import InputError
from forcesense.ftsensor.netft.protocol import INT32_MAX, INT32_MIN, RECORD, UINT32_MAX
from forcesense.ftsensor.netft.simsensor import SimulatedSensor, deterministic_counts
from forcesense.units import force_factor, torque_factor

__all__ = ["SIM_STATUS", "RecordSource", "SimBoxLog", "SimStreamConfig"]

SIM_STATUS = 0x80000000
"""Status word of the records ``status_every`` marks (bit 31: the box's error flag)."""
_BLOCK = 512
_GARBAGE_LENGTHS = (0, 1, 8, 35, 37, 72, 200)

Send = Callable[[bytes, "int | None"], None]


@dataclass(frozen=True)
class SimBoxLog:
    """What the box did in its current (or last) stream.

    Attributes:
        streams: start requests served since the box started.
        samples: records generated in this stream (sent or dropped).
        datagrams: datagrams sent in this stream (duplicates and garbage included).
        dropped: records not sent. duplicated: records sent twice. reordered: records sent
            after the next one. garbage: datagrams of a wrong length sent.
        biases: bias requests served. bad_requests: requests ignored (bad length or header,
            unknown command). send_failures: datagrams the kernel refused to send.
        streaming: the stream is still running.
    """

    streams: int
    samples: int
    datagrams: int
    dropped: int
    duplicated: int
    reordered: int
    garbage: int
    biases: int
    bad_requests: int
    send_failures: int
    streaming: bool

    @property
    def expected_lost(self) -> int:
        """Lost records a client must count: dropped + reordered (late ones stay lost)."""
        return self.dropped + self.reordered

    @property
    def expected_out_of_order(self) -> int:
        """Out-of-order records a client must count."""
        return self.reordered

    @property
    def expected_duplicates(self) -> int:
        """Duplicates a client must count."""
        return self.duplicated

    def to_dict(self) -> dict[str, Any]:
        """Return the log, with the expected counts, as plain Python types."""
        return asdict(self) | {
            "expected_lost": self.expected_lost,
            "expected_out_of_order": self.expected_out_of_order,
            "expected_duplicates": self.expected_duplicates,
        }


def _fraction(value: float, name: str) -> float:
    v = positive(value, name, allow_zero=True)
    if v >= 1.0:
        raise InputError(f"{name} is a fraction of records, in [0, 1); got {v}", field=name)
    return v


@dataclass(frozen=True)
class SimStreamConfig:
    """What a simulated box streams: rate, counts per unit, injected faults (validated).

    The one place that holds the defaults and the checks of a simulated stream;
    :class:`~forcesense.ftsensor.netft.simbox.SimBox` takes these fields as keywords.

    Attributes:
        rate_hz: [Hz] record rate (default 7000).
        counts_per_force: counts per ``force_unit`` (``cfgcpf``, default 1,000,000).
        counts_per_torque: counts per ``torque_unit`` (``cfgcpt``, default 1,000,000).
        force_unit: force unit of the box (``scfgfu``, default ``"N"``).
        torque_unit: torque unit of the box (``scfgtu``, default ``"N-m"``).
        deterministic: send ``deterministic_counts(rdt_sequence)`` instead of the sensor.
        drop: fraction of records not sent, in [0, 1).
        duplicate: fraction of records sent twice, in [0, 1).
        reorder: fraction of records sent after the next one, in [0, 1); ``drop + duplicate
            + reorder`` must stay below 1.
        garbage: fraction of records preceded by a datagram of a wrong length, in [0, 1).
        status_every: records whose ``rdt_sequence`` is a multiple of this carry the status
            word :data:`SIM_STATUS` (0 = never; negative values count as 0).
        first_sequence: ``rdt_sequence`` of the first record of each stream (uint32, default 1).
        seed: seed of the fault injection.
        record: keep ``sent_sequences`` and ``truth``.

    Raises:
        GeometryError: a non-positive rate or count per unit, a negative fraction.
        InputError: a fraction of 1 or more, faults summing to 1 or more, ``first_sequence``
            outside uint32.
        UnitError: a unit :mod:`forcesense.units` does not know.
    """

    rate_hz: float = 7000.0
    counts_per_force: float = 1_000_000
    counts_per_torque: float = 1_000_000
    force_unit: str = "N"
    torque_unit: str = "N-m"
    deterministic: bool = False
    drop: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    garbage: float = 0.0
    status_every: int = 0
    first_sequence: int = 1
    seed: int = 0
    record: bool = False

    def __post_init__(self) -> None:
        checked: dict[str, Any] = {
            "rate_hz": positive(self.rate_hz, "rate_hz", unit="Hz"),
            "counts_per_force": positive(self.counts_per_force, "counts_per_force"),
            "counts_per_torque": positive(self.counts_per_torque, "counts_per_torque"),
        }
        force_factor(self.force_unit, field="force_unit")
        torque_factor(self.torque_unit, field="torque_unit")
        checked["deterministic"] = bool(self.deterministic)
        for name in ("drop", "duplicate", "reorder"):
            checked[name] = _fraction(getattr(self, name), name)
        if checked["drop"] + checked["duplicate"] + checked["reorder"] >= 1.0:
            raise InputError("drop + duplicate + reorder must be below 1", field="drop")
        checked["garbage"] = _fraction(self.garbage, "garbage")
        checked["status_every"] = max(0, int(self.status_every))
        if not 0 <= int(self.first_sequence) <= UINT32_MAX:
            raise InputError("first_sequence must be in 0..2**32 - 1", field="first_sequence")
        checked["first_sequence"] = int(self.first_sequence)
        checked["record"] = bool(self.record)
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_options(cls, base: SimStreamConfig | None = None, **options: Any) -> SimStreamConfig:
        """``base`` (default: the defaults) with the fields in ``options`` replaced.

        Raises:
            InputError: an option that is no field of :class:`SimStreamConfig`.
        """
        unknown = sorted(set(options) - {f.name for f in fields(cls)})
        if unknown:
            valid = ", ".join(f.name for f in fields(cls))
            raise InputError(
                f"unknown simulated-box option(s) {', '.join(unknown)}; use: {valid}",
                field=unknown[0],
            )
        return cls(**options) if base is None else replace(base, **options)


class RecordSource:
    """Generate, pace and corrupt the records of a simulated box (see :class:`SimBox`).

    Args:
        sensor: the simulated sensor whose measurements are sent.
        config: the stream's settings (:class:`SimStreamConfig`).
    """

    def __init__(self, sensor: SimulatedSensor, config: SimStreamConfig) -> None:
        if not isinstance(config, SimStreamConfig):
            got = type(config).__name__
            raise InputError(f"config must be a SimStreamConfig, got {got}", field="config")
        self.sensor = sensor
        self.config = config
        self.rate_hz = config.rate_hz
        self.cpf, self.cpt = config.counts_per_force, config.counts_per_torque
        self.force_unit, self.torque_unit = config.force_unit, config.torque_unit
        self._to_counts = np.array(
            [self.cpf / force_factor(config.force_unit)] * 3
            + [self.cpt / torque_factor(config.torque_unit)] * 3
        )
        self.deterministic = config.deterministic
        self._faults = (config.drop, config.duplicate, config.reorder)
        self._garbage = config.garbage
        self.status_every = config.status_every
        self.first_sequence = config.first_sequence
        self._rng = np.random.default_rng(config.seed)
        self.record = config.record
        self.streams = self.biases = self.bad_requests = 0
        self.active = False
        # the bias survives a new stream, as on a box
        self._offset: tuple[int, ...] = (0,) * 6
        self._last_raw: tuple[int, ...] = (0,) * 6
        self.begin(0)
        self.active = False

    def begin(self, count: int) -> None:
        """Start a stream of ``count`` records (0 = unlimited), paced from now."""
        self.count, self.active = count, True
        self.i = self.datagrams = self.garbage = self.send_failures = 0
        self.faults = [0, 0, 0]
        self._held: bytes | None = None
        self._block: list[list[int]] = []
        self._block_true: list[list[float]] | None = None
        self._block_at = 0
        self._t0 = time.monotonic()
        self.sent_sequences: list[int] = []
        self.truth: dict[int, tuple[tuple[int, ...], tuple[float, ...] | None]] = {}

    def end(self) -> None:
        """End the stream (a held-back record is never sent)."""
        self.active = False
        self._held = None

    def bias(self) -> None:
        """Zero the current output: subtract the newest raw counts from every later record."""
        self.biases += 1
        self._offset = self._last_raw

    def next_deadline(self) -> float:
        """[s] monotonic time at which the next record is due."""
        return self._t0 + self.i / self.rate_hz

    def log(self) -> SimBoxLog:
        """What the current (or last) stream sent and injected."""
        return SimBoxLog(
            streams=self.streams,
            samples=self.i,
            datagrams=self.datagrams,
            dropped=self.faults[0],
            duplicated=self.faults[1],
            reordered=self.faults[2],
            garbage=self.garbage,
            biases=self.biases,
            bad_requests=self.bad_requests,
            send_failures=self.send_failures,
            streaming=self.active,
        )

    def _raw(self, i: int, seq: int) -> tuple[tuple[int, ...], tuple[float, ...] | None]:
        if self.deterministic:
            return deterministic_counts(seq), None
        if self._block_at >= len(self._block):
            n = _BLOCK if self.count == 0 else min(_BLOCK, self.count - i)
            t = (i + np.arange(n)) / self.rate_hz
            measured, true = self.sensor.measure(t)
            counts = np.clip(np.rint(measured * self._to_counts), INT32_MIN, INT32_MAX)
            self._block = counts.astype(np.int64).tolist()
            self._block_true = true.tolist() if self.record else None
            self._block_at = 0
        j = self._block_at
        self._block_at += 1
        true_row = None if self._block_true is None else tuple(self._block_true[j])
        return tuple(self._block[j]), true_row

    def _send(self, send: Send, packet: bytes, seq: int | None) -> None:
        try:
            send(packet, seq)
        except OSError:
            self.send_failures += 1
            return
        self.datagrams += 1
        if self.record and seq is not None:
            self.sent_sequences.append(seq)

    def emit(self, send: Send) -> None:
        """Generate the next record and send it, faults included, through ``send``."""
        i = self.i
        seq = (self.first_sequence + i) & UINT32_MAX
        raw, true = self._raw(i, seq)
        self._last_raw = raw
        off = self._offset
        counts: tuple[int, ...] = raw
        if any(off):
            pairs = zip(raw, off, strict=True)
            counts = tuple(max(INT32_MIN, min(INT32_MAX, c - o)) for c, o in pairs)
        if self.deterministic:
            ft = (seq * 3 + 11) & UINT32_MAX
        else:
            ft = (i * max(1, round(7000.0 / self.rate_hz))) & UINT32_MAX
        every = self.status_every
        status = SIM_STATUS if every and seq % every == 0 else 0
        packet = RECORD.pack(seq, ft, status, *counts)
        if self.record:
            self.truth[seq] = (counts, true)
        rng = self._rng
        if self._garbage and rng.random() < self._garbage:
            length = int(rng.choice(_GARBAGE_LENGTHS))
            self._send(send, bytes(rng.integers(0, 256, length, dtype=np.uint8)), None)
            self.garbage += 1
        last = self.count != 0 and i == self.count - 1
        if self._held is not None:
            held, self._held = self._held, None
            self._send(send, packet, seq)
            self._send(send, held, RECORD.unpack_from(held)[0])
        else:
            drop, dup, reorder = self._faults
            fault = -1
            if (drop or dup or reorder) and i > 0 and not last:
                u = rng.random()
                bounds = (drop, drop + dup, drop + dup + reorder)
                fault = next((k for k, b in enumerate(bounds) if u < b), -1)
            if fault >= 0:
                self.faults[fault] += 1
            if fault == 2:
                self._held = packet
            elif fault != 0:
                self._send(send, packet, seq)
                if fault == 1:
                    self._send(send, packet, seq)
        self.i = i + 1
        if last:
            self.end()
