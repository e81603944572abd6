"""Errors of bag reading, and the record of where a damaged bag breaks.

See :mod:`forcesense.io.bags.read`. Every error is a :class:`~forcesense.recording.RecordingError`
(so a :class:`~forcesense.errors.ForcesenseError`) carrying the bag's path and, where it
applies, the topic, message type or joint names involved. :class:`BagDamage` is one break in
a damaged file (byte offset [bytes] into the file, receive time of the last message before it
[ns]); the scanners of :mod:`forcesense.io.bags.scan` collect them, :class:`BagCorruptError`
raises them (``strict=True``) and :class:`BagDamageWarning` reports them otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

from forcesense.recording import RecordingError

__all__ = [
    "BagCorruptError",
    "BagDamage",
    "BagDamageWarning",
    "BagError",
    "BagTopicError",
    "BagTypeError",
    "EmptyTopicError",
    "JointNameError",
]


class BagError(RecordingError):
    """A bag cannot be read as asked.

    Attributes:
        path: the bag, when known.
    """

    def __init__(self, message: str, *, path: str | None = None, field: str | None = None):
        super().__init__(message, field=field)
        self.path = path


class BagTopicError(BagError):
    """A topic the mapping needs is not in the bag (the message lists the topics present).

    Attributes:
        topic: the missing topic. available: ``{topic: type}`` of the bag.
    """

    def __init__(self, message: str, *, topic: str, available: Mapping[str, str], path: str):
        super().__init__(message, path=path, field=topic)
        self.topic = topic
        self.available = dict(available)


class EmptyTopicError(BagError):
    """A topic the mapping needs is in the bag but holds no (readable) messages."""


class BagTypeError(BagError):
    """A topic has a message type forcesense cannot read as asked, or no known definition.

    Attributes:
        msgtype: the type.
    """

    def __init__(self, message: str, *, msgtype: str, path: str, field: str | None = None):
        super().__init__(message, path=path, field=field)
        self.msgtype = msgtype


class JointNameError(BagError):
    """The joint names in a bag do not match the model's (the message lists both).

    Attributes:
        bag_names: the names in the bag (after ``joint_map``). model_names: the model's.
    """

    def __init__(
        self, message: str, *, bag_names: Sequence[str], model_names: Sequence[str], path: str
    ):
        super().__init__(message, path=path, field="joint_names")
        self.bag_names = tuple(bag_names)
        self.model_names = tuple(model_names)


@dataclass(frozen=True)
class BagDamage:
    """Where a bag file breaks.

    Attributes:
        file: the file (a ROS 2 bag folder may hold several).
        offset: byte offset of the record that could not be read, or None (sqlite3).
        error: what was wrong.
        messages_read: messages read from the file before the break.
        last_time_ns: receive time of the last message read before it [ns], or None.
        resumed: whether reading went on after the damaged part (a corrupt chunk is skipped;
            a file cut short ends there).
    """

    file: str
    offset: int | None
    error: str
    messages_read: int
    last_time_ns: int | None = None
    resumed: bool = False

    def describe(self) -> str:
        """One line for people."""
        where = f" at byte {self.offset}" if self.offset is not None else ""
        after = "; reading went on after it" if self.resumed else "; the rest is lost"
        return (
            f"{self.file}{where}: {self.error} (after {self.messages_read} readable "
            f"message(s){after})"
        )

    def to_dict(self) -> dict[str, Any]:
        """The damage as a JSON-able dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class BagCorruptError(BagError):
    """A bag is damaged (``strict=True``) or holds nothing readable.

    Attributes:
        damage: where it breaks. messages_read: messages read in all.
    """

    def __init__(self, message: str, *, damage: Sequence[BagDamage], messages_read: int, path: str):
        super().__init__(message, path=path)
        self.damage = tuple(damage)
        self.messages_read = messages_read


class BagDamageWarning(UserWarning):
    """A bag was damaged; what was readable was read (see ``metadata["bag"]["damage"]``)."""
