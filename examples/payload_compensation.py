"""Level 1 in use: identify a tool on a wrist F/T sensor, then remove it at every orientation.

A 1.2 kg tool with an offset centre of mass and a sensor bias is read at 24 well-conditioned
orientations (0.02 N / N·m noise); the tool's mass, centre of mass and the bias are identified
with their uncertainties, and a streaming compensator turns raw readings at new orientations
into the contact wrench (zero here: no contact). Ends with the largest compensated force [N].

Usage::

    python examples/payload_compensation.py
"""

from __future__ import annotations

import numpy as np

from forcesense.ftsensor import (
    FTReading,
    GravityCompensator,
    Payload,
    identify_payload,
    suggest_poses,
    tool_wrench,
)


def main() -> float:
    rng = np.random.default_rng(0)
    tool = Payload(1.2, [0.01, -0.005, 0.06], [1.5, -0.7, 3.0, 0.05, -0.02, 0.01])  # to recover
    poses = suggest_poses(24, rng).R_world_sensor  # sensor orientations in the world
    readings = tool_wrench(tool, poses) + tool.bias + rng.normal(size=(24, 6)) * 0.02
    ident = identify_payload(readings, poses)
    found = ident.payload
    print(f"mass {found.mass:.4f} kg (true 1.2), "
          f"CoM {np.round(found.com_in_sensor, 4)} m (true [0.01 -0.005 0.06])")  # fmt: skip

    comp = GravityCompensator(ident.payload, drift_tracking="bias")
    new_poses = suggest_poses(10, np.random.default_rng(1)).R_world_sensor  # unseen
    raw = tool_wrench(tool, new_poses) + tool.bias
    forces = np.array([comp.update(FTReading(w, R)).wrench.force for w, R in
                       zip(raw, new_poses, strict=True)])  # fmt: skip
    worst = float(np.abs(forces).max())
    print(f"largest compensated force at 10 new orientations: {worst:.4f} N")
    return worst


if __name__ == "__main__":
    main()
