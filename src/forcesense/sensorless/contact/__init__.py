"""Where and how hard the robot is touched: contact wrenches, observability, localization, tracking.

From an external joint torque τ_ext = J_cᵀ·W: the wrench at a known point (:mod:`.wrench`, with
the observability of each axis, :mod:`.observability`), the contact point on the link meshes
(:mod:`.localization`, two contacts in :mod:`.multicontact`), and a contact followed over time
(:mod:`.tracking`).
"""

from __future__ import annotations

from forcesense.sensorless.contact.localization import (
    DEFAULT_BASE_NOISE,
    DEFAULT_CLEARANCE,
    DEFAULT_SPACING,
    ContactLocalization,
    ContactLocalizer,
    LinkFit,
    LinkSurfaceSamples,
    SurfaceSampling,
    localize_contact,
)
from forcesense.sensorless.contact.multicontact import (
    TWO_CONTACT_PARAMETERS,
    ContactEstimate,
    TwoContactFit,
    TwoContactLocalization,
    localize_two_contacts,
)
from forcesense.sensorless.contact.observability import (
    ADAPTIVE_WINDOW,
    AXES,
    DEFAULT_DAMPING,
    DEFAULT_RTOL,
    ContactWrenchEstimate,
    ObservabilityReport,
    analyze_observability,
    damping_value,
    describe_direction,
    noise_cov,
    padded_svd,
    point_mesh_distance,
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
    EndEffectorWrench,
    build_contact_problem,
    check_contact_point,
    contact_jacobian,
    contact_mask,
    end_effector_wrench,
    estimate_contact_wrench,
    solve_contact_problem,
)

__all__ = [
    "ADAPTIVE_WINDOW",
    "AXES",
    "ContactEstimate",
    "ContactLocalization",
    "ContactLocalizer",
    "ContactProblem",
    "ContactTracker",
    "ContactWrenchEstimate",
    "ContactWrenchEstimator",
    "DEFAULT_BASE_NOISE",
    "DEFAULT_CLEARANCE",
    "DEFAULT_DAMPING",
    "DEFAULT_RTOL",
    "DEFAULT_SPACING",
    "EndEffectorWrench",
    "LinkFit",
    "LinkSurfaceSamples",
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
    "point_mesh_distance",
    "solve_contact_problem",
    "solver_setup",
]
