"""``forcesense ftsensor-sim``: write a simulated calibration load set."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from forcesense.cli.common import add_json, emit
from forcesense.errors import InputError
from forcesense.ftsensor import (
    CrossBeamSensor,
    ForceSensor3,
    StewartSensor,
    random_loads,
    simulate_loadset,
)
from forcesense.io.table import write_table

__all__ = ["SENSORS", "register", "run_sim"]

SENSORS = {
    "crossbeam": CrossBeamSensor.default,
    "stewart": StewartSensor.default,
    "force3": ForceSensor3.default,
}


def register(sub: Any) -> None:
    """Register the subcommand on the ``forcesense`` parser."""
    p = sub.add_parser(
        "ftsensor-sim",
        help="write a simulated calibration load set for a cross-beam, Stewart or 3-axis sensor",
        description="Simulate a sensor (elastic structure, quarter bridges, amplifier, ADC, gauge "
        "noise) under random loads in its linear region and write the gauge signals [µε] and "
        "applied wrenches [N, N·m] as CSV, ready for `forcesense calibrate`.",
    )
    p.add_argument("-o", "--output", type=Path, required=True, help="CSV to write")
    p.add_argument("--sensor", choices=tuple(SENSORS), default="crossbeam")
    p.add_argument("--loads", type=int, default=120, help="number of loads")
    p.add_argument("--noise", type=float, default=1.0, help="gauge noise rms [µε]")
    p.add_argument("--bits", type=int, default=16, help="ADC resolution [bit]")
    p.add_argument("--offsets", type=float, default=20.0, help="gauge zero offsets rms [µε]")
    p.add_argument(
        "--temperature-range",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        help="[K]: each load session at a random temperature change in this range from "
        "the bridges' balance temperature (written as column dT); default isothermal",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of loads and noise")
    p.add_argument(
        "--sensor-seed",
        type=int,
        default=0,
        help="seed of the sensor's own zero offsets (keep it for one sensor)",
    )
    add_json(p)
    p.set_defaults(handler=run_sim)


def run_sim(args: argparse.Namespace) -> int:
    """``forcesense ftsensor-sim``."""
    if args.loads < 1:
        raise InputError("--loads must be at least 1", field="--loads")
    if args.noise < 0 or args.offsets < 0:
        raise InputError("--noise and --offsets must be non-negative [µε]", field="--noise")
    structure = SENSORS[args.sensor]()
    sensor_rng = np.random.default_rng(args.sensor_seed)
    offsets = sensor_rng.normal(size=structure.n_gauges)
    # this sensor's gauges: thermal output 2 µε/K on average, 0.5 µε/K gauge-to-gauge spread
    thermal = (2.0 + 0.5 * sensor_rng.normal(size=structure.n_gauges)) * 1e-6
    rng = np.random.default_rng(args.seed)
    loads = random_loads(structure, args.loads, rng)
    t_range = args.temperature_range
    if t_range is not None and not np.all(np.isfinite(t_range)):
        raise InputError("--temperature-range takes two finite numbers [K]")
    delta_t = None
    if t_range is not None:
        per_session = rng.uniform(min(t_range), max(t_range), (args.loads + 5) // 6)
        delta_t = np.repeat(per_session, 6)[: args.loads]
    ls = simulate_loadset(
        structure,
        loads,
        rng,
        strain_noise_rms=args.noise * 1e-6,
        bits=args.bits,
        gauge_offsets=offsets * args.offsets * 1e-6,
        delta_temperature=delta_t,
        thermal_output=thermal,
    )
    write_table(
        args.output,
        ls.columns(),
        comment=f"forcesense ftsensor-sim --sensor {args.sensor} --noise {args.noise} "
        f"--bits {args.bits} --seed {args.seed}: signals s* [microstrain], "
        f"wrench [N, N m] in the sensor frame, group = load session",
    )
    rated = structure.rated_load()
    payload = {
        "output": str(args.output),
        "sensor": args.sensor,
        "loads": len(loads),
        "gauges": structure.n_gauges,
        "axis_names": structure.axis_names,
        "rated_load": rated,
    }
    text = (
        f"wrote {args.output}: {len(loads)} loads on a {args.sensor} sensor with "
        f"{structure.n_gauges} gauges\nrated loads: "
        + ", ".join(f"{a} {v:.4g}" for a, v in zip(structure.axis_names, rated, strict=True))
    )
    emit(args, payload, text)
    return 0
