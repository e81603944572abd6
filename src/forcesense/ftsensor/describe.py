"""Directions as text, for the messages that say what a load set or a fit cannot observe."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from forcesense._validate import FloatArray

__all__ = ["describe_combination", "describe_direction"]


def describe_direction(v: FloatArray, frame: str) -> str:
    """A unit direction ``v`` (3,) as text, sign-normalized, naming the axis it lies along."""
    i = int(np.argmax(np.abs(v)))
    v = v if v[i] > 0 else -v
    text = "[" + ", ".join(f"{x:+.3f}" for x in v) + f"] in the {frame} frame"
    return text + (f" (the {frame}'s {'xyz'[i]} axis)" if v[i] > 0.995 else "")


def describe_combination(v: FloatArray, names: Sequence[str]) -> str:
    """A combination ``v`` of named axes as text, largest first: ``"+0.71·Fx -0.70·My"``.

    Components below a fifth of the largest are left out.
    """
    order = np.argsort(-np.abs(v))
    parts = [f"{v[i]:+.2f}·{names[i]}" for i in order if abs(v[i]) > 0.2 * np.abs(v).max()]
    return " ".join(parts)
