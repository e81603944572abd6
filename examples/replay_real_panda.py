"""Replaying a real recording: the real Franka Panda of Gaz et al. / Cognetti in free motion.

A cut of the public exciting-trajectory dataset (tests/data/panda_freespace_cognetti, with its
licence) is read with the bundled reader and replayed through the momentum observer and the
flange wrench; in free motion the true external torque is zero, so what remains is the model's
error. Ends with the largest per-joint RMS of τ_ext [N·m] (the CLI's ``forcesense estimate``
prints the same table).

Usage::

    python examples/replay_real_panda.py
"""

from __future__ import annotations

from pathlib import Path

from forcesense.io.realdata import load_panda_cognetti
from forcesense.robot import load_robot
from forcesense.sensorless import replay

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "panda_freespace_cognetti"


def main() -> float:
    rec = load_panda_cognetti(DATA)
    robot = load_robot("panda")
    log, summary = replay(rec, robot)  # joint torques in, τ_ext and the flange wrench out
    print(f"{summary.samples} samples, {summary.duration_s:.2f} s at {summary.rate_hz:.0f} Hz; "
          f"{len(log.estimates)} estimates")  # fmt: skip
    rms = summary.tau_ext_rms  # after the observer settled
    for name, value in zip(summary.joint_names, rms, strict=True):
        print(f"  {name:14s} RMS τ_ext {value:6.3f} N·m")
    worst = float(rms.max())
    print(f"largest RMS τ_ext in free motion: {worst:.3f} N·m")
    return worst


if __name__ == "__main__":
    main()
