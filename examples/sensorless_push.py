"""Level 2: a Panda feels a push on its forearm with no force sensor (MuJoCo twin as truth).

The MuJoCo twin of the Panda URDF holds its pose while a 15 N push acts on panda_link5; the
momentum observer estimates τ_ext from the (noisy) joint torques, and τ_ext = J_cᵀ·W is solved
for the force at the pushed point. Ends with the force error against the simulator's truth [N].
Needs the ``sim`` extra.

Usage::

    python examples/sensorless_push.py
"""

from __future__ import annotations

import numpy as np

from forcesense.robot import load_robot
from forcesense.sensorless import ContactWrenchEstimator, JointTorqueInput, MomentumObserver
from forcesense.sim import JointReference, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce
from forcesense.sim.scenarios import home


def main() -> float:
    robot = load_robot("panda")
    point_in_link = np.array([0.0, 0.05, 0.0])  # on panda_link5 [m]
    push = ScriptedForce("panda_link5", point_in_link, [0.0, 0.0, -15.0], Push(0.3, 1.2))
    rec = simulate(robot, duration=1.6, reference=JointReference.hold(home(robot)),
                   sensors=SensorSuite(torque_noise=0.05, encoder_counts=2**18),
                   contacts=[push], seed=0)  # fmt: skip

    observer = MomentumObserver(robot, JointTorqueInput(robot, torque_noise=0.05), gain=50.0)
    series = observer.run(rec)  # the same numbers as observer.update(sample) per sample
    contact = ContactWrenchEstimator(robot, "panda_link5", point_in_link, "force",
                                     torque_noise=0.05)  # fmt: skip
    k = 1000  # t = 1.0 s, mid-push
    est = contact.update(rec.q[k], series.tau_ext[k])
    force_true = rec.contacts[0].force_in_world[k]
    print("τ_ext true [N·m]", rec.tau_ext[k].round(2))
    print("τ_ext est  [N·m]", series.tau_ext[k].round(2))
    print("force est  [N]  ", est.vector[:3].round(2), "±", est.std[:3].round(2))
    print("force true [N]  ", force_true.round(2))
    error = float(np.linalg.norm(est.vector[:3] - force_true))
    print(f"force error: {error:.3f} N")
    return error


if __name__ == "__main__":
    main()
