"""Where and how hard the robot is touched: contact wrenches, observability, localization, tracking.

From an external joint torque τ_ext = J_cᵀ·W: the wrench at a known point (:mod:`.wrench`,
which builds the problem; :mod:`.solve`, the damped least-squares solve and its result; the
observability of each axis, :mod:`.observability`; the torque noise model, :mod:`.noise`),
the contact point on the link meshes (:mod:`.localization`, two contacts in
:mod:`.multicontact` with its pair search in :mod:`.pairs`), and a contact followed over time
(:mod:`.tracking`, its particles in :mod:`.particles`).
"""

from __future__ import annotations

from forcesense._moved import renamed_names
from forcesense.sensorless.contact.end_effector import EndEffectorWrench, end_effector_wrench
from forcesense.sensorless.contact.localization import (
    DEFAULT_BASE_NOISE,
    DEFAULT_CLEARANCE,
    DEFAULT_MAX_SPREAD,
    DEFAULT_MODEL_ERROR,
    DEFAULT_SPACING,
    ContactLocalization,
    ContactLocalizer,
    LinkFit,
    LinkSurfaceSamples,
    ModelError,
    SurfaceSampling,
    localize_contact,
)
from forcesense.sensorless.contact.multicontact import (
    TWO_CONTACT_PARAMETERS,
    LocalizedContact,
    TwoContactFit,
    TwoContactLocalization,
    localize_two_contacts,
)
from forcesense.sensorless.contact.noise import noise_cov
from forcesense.sensorless.contact.observability import (
    AXES,
    DEFAULT_RTOL,
    ObservabilityReport,
    analyze_observability,
    describe_direction,
    padded_svd,
)
from forcesense.sensorless.contact.solve import (
    ADAPTIVE_WINDOW,
    DEFAULT_DAMPING,
    ContactWrenchEstimate,
    damping_value,
    solver_setup,
)
from forcesense.sensorless.contact.tracking import (
    ContactTracker,
    TrackState,
)
from forcesense.sensorless.contact.wrench import (
    SURFACE_TOL,
    ContactProblem,
    ContactWrenchEstimator,
    build_contact_problem,
    check_contact_point,
    contact_jacobian,
    contact_mask,
    estimate_contact_wrench,
    solve_contact_problem,
)

__all__ = [
    "ADAPTIVE_WINDOW",
    "AXES",
    "ContactLocalization",
    "ContactLocalizer",
    "ContactProblem",
    "ContactTracker",
    "ContactWrenchEstimate",
    "ContactWrenchEstimator",
    "DEFAULT_BASE_NOISE",
    "DEFAULT_CLEARANCE",
    "DEFAULT_DAMPING",
    "DEFAULT_MAX_SPREAD",
    "DEFAULT_MODEL_ERROR",
    "DEFAULT_RTOL",
    "DEFAULT_SPACING",
    "EndEffectorWrench",
    "LinkFit",
    "LinkSurfaceSamples",
    "LocalizedContact",
    "ModelError",
    "ObservabilityReport",
    "SURFACE_TOL",
    "SurfaceSampling",
    "TWO_CONTACT_PARAMETERS",
    "TrackState",
    "TwoContactFit",
    "TwoContactLocalization",
    "analyze_observability",
    "build_contact_problem",
    "check_contact_point",
    "contact_jacobian",
    "contact_mask",
    "damping_value",
    "describe_direction",
    "end_effector_wrench",
    "estimate_contact_wrench",
    "localize_contact",
    "localize_two_contacts",
    "noise_cov",
    "padded_svd",
    "solve_contact_problem",
    "solver_setup",
]

# renamed or moved out of this face in 0.2.0
_RENAMED = {
    "ContactEstimate": "LocalizedContact",
    "point_mesh_distance": "forcesense.robot.meshes.point_mesh_distance",
}

__getattr__ = renamed_names(__name__, _RENAMED)
