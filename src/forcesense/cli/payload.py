"""``forcesense payload``: identify a tool's mass, centre of mass and the sensor bias."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from forcesense._atomic import atomic_write_text
from forcesense.cli.common import add_json, emit, names, numbers, wrench_columns
from forcesense.ftsensor import identify_payload
from forcesense.io.table import read_table, select_columns

__all__ = ["register", "run_payload"]


def register(sub: Any) -> None:
    """Register the subcommand on the ``forcesense`` parser."""
    p = sub.add_parser(
        "payload",
        help="identify a tool (mass, centre of mass) and the sensor bias from static readings",
        description="Identify the tool mounted on a wrist F/T sensor and the sensor's bias from "
        "readings at several orientations, with no contact. READINGS.csv has one row per pose: "
        "the sensor orientation in the base frame as a quaternion (columns qx qy qz qw) and the "
        "reading (Fx Fy Fz Mx My Mz [N, N·m], sensor frame).",
    )
    p.add_argument("readings", type=Path, help="CSV with a header row")
    p.add_argument("--quaternion", help="quaternion columns x,y,z,w (default qx,qy,qz,qw)")
    p.add_argument("--wrench", help="wrench columns (default Fx,Fy,Fz,Mx,My,Mz)")
    p.add_argument(
        "--gravity", help="gravity in the base frame gx,gy,gz [m/s²] (default 0,0,-9.80665)"
    )
    p.add_argument("-o", "--output", type=Path, help="write the identified payload as JSON")
    add_json(p)
    p.set_defaults(handler=run_payload)


def run_payload(args: argparse.Namespace) -> int:
    """``forcesense payload``."""
    table = read_table(args.readings)
    qcols = names(args.quaternion, "--quaternion") or ["qx", "qy", "qz", "qw"]
    wcols = names(args.wrench, "--wrench") or wrench_columns(list(table))
    quats = select_columns(table, qcols, "quaternion", str(args.readings))
    wrench = select_columns(table, wcols, "wrench", str(args.readings))
    gravity = numbers(args.gravity, "--gravity", 3) or [0.0, 0.0, -9.80665]
    ident = identify_payload(wrench, quats, gravity_in_world=gravity)
    p = ident.payload
    payload = {"source": str(args.readings), **ident.to_dict()}
    if args.output is not None:
        atomic_write_text(args.output, json.dumps(payload, indent=1) + "\n")
    c, cs = p.com_in_sensor * 1e3, ident.com_std * 1e3
    text = "\n".join(
        [
            f"{ident.n_samples} readings, condition number {ident.condition_number:.3g}",
            f"mass            {p.mass:.5f} ± {ident.mass_std:.5f} kg",
            "centre of mass  "
            + ", ".join(f"{v:.3f} ± {s:.3f}" for v, s in zip(c, cs, strict=True))
            + " mm (sensor frame)",
            "bias force      "
            + ", ".join(f"{v:.4f}" for v in p.bias[:3])
            + " N  (± "
            + ", ".join(f"{v:.4f}" for v in ident.bias_std[:3])
            + ")",
            "bias torque     "
            + ", ".join(f"{v:.5f}" for v in p.bias[3:])
            + " N·m (± "
            + ", ".join(f"{v:.5f}" for v in ident.bias_std[3:])
            + ")",
            "residual RMS    "
            + ", ".join(f"{v:.3g}" for v in ident.residual_rms)
            + "  [N x3, N·m x3]",
        ]
        + ([f"wrote {args.output}"] if args.output is not None else [])
    )
    emit(args, payload, text)
    return 0 if np.isfinite(p.mass) else 2
