"""The F/T sensor level's subcommands: calibrate, apply, atical, ftsensor-sim, payload."""

from __future__ import annotations

from typing import Any

from forcesense.cli import apply, atical, calibrate, ftsensor_sim, payload

__all__ = ["register"]


def register(sub: Any) -> None:
    """Register the F/T sensor subcommands on the ``forcesense`` parser."""
    for module in (calibrate, apply, atical, ftsensor_sim, payload):
        module.register(sub)
