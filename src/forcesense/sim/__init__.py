"""The MuJoCo twin of a robot: exact dynamics, sensors, friction, mismatch, the 1 kHz runner.

Needs the optional ``mujoco`` package (``pip install 'forcesense[sim]'``). Build a twin with
:class:`TwinBuilder` (``TwinBuilder(robot).build()``), or simulate straight away::

    from forcesense.robot import load_robot
    from forcesense.sim import JointReference, SensorSuite, simulate

    robot = load_robot("panda")
    rec = simulate(robot, duration=2.0,
                   reference=JointReference.random_smooth(robot, seed=1),
                   sensors=SensorSuite.typical(robot, ft_frame="panda_link8"), seed=1)

Contact sources plug into :func:`simulate` through :class:`ContactSource` (:mod:`.hooks`).
"""

from forcesense.errors import MissingDependencyError

try:
    import mujoco  # noqa: F401
except ImportError:  # pragma: no cover
    raise MissingDependencyError("mujoco", "sim") from None

from forcesense.sim.controller import CONTROL_MODES, JointController, JointReference
from forcesense.sim.hooks import ContactSample, ContactSource
from forcesense.sim.runner import SimulationError, build_twin, simulate
from forcesense.sim.scenarios import SCENARIOS, Scenario, build_scenario, run_scenario
from forcesense.sim.sensors import JointFriction, ModelMismatch, MotorDrive, SensorSuite
from forcesense.sim.twin import (
    OBJECT_CONAFFINITY,
    OBJECT_CONTYPE,
    ROBOT_CONAFFINITY,
    ROBOT_CONTYPE,
    Twin,
    TwinBuilder,
    TwinError,
)

__all__ = [
    "SCENARIOS",
    "Scenario",
    "build_scenario",
    "run_scenario",
    "CONTROL_MODES",
    "OBJECT_CONAFFINITY",
    "OBJECT_CONTYPE",
    "ROBOT_CONAFFINITY",
    "ROBOT_CONTYPE",
    "ContactSample",
    "ContactSource",
    "MotorDrive",
    "JointController",
    "JointFriction",
    "JointReference",
    "ModelMismatch",
    "SensorSuite",
    "SimulationError",
    "Twin",
    "TwinBuilder",
    "TwinError",
    "build_twin",
    "simulate",
]
