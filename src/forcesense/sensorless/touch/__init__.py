"""Touch trajectories and gestures on a link: strokes, virtual buttons, stroke recognition.

Everything here works on a stream of contact points, independent of where they come from (the
:class:`~forcesense.sensorless.contact.localization.ContactLocalizer`, a tracker, a skin, a
simulator): per sample a time t [s], the link touched, the contact point in that link's frame
[m], the force magnitude [N] and a contact flag.

**Strokes** (:class:`StrokeRecorder`, :class:`Stroke`). A stroke starts when the contact flag
is set and the force reaches ``on_force`` and lasts while the force stays above ``off_force``
(< ``on_force``: hysteresis) on the same link; it ends once the contact has been lost (flag
cleared, force under ``off_force``, another link, a non-finite point) for ``release_time``
(shorter drop-outs are bridged, their samples skipped). Strokes shorter than ``min_duration``
or with fewer than 3 samples (taps) are dropped. The points are then smoothed in time: a running
median over ``median_window`` samples removes outliers, then a local-linear Gaussian kernel
regression of bandwidth ``smoothing_time`` [s] (a zero-phase low-pass that handles irregular
sample times and does not pull the ends inwards); the smoothed path is resampled by arc length
every ``spacing`` [m] (:attr:`Stroke.path`). Points can be snapped back onto the link's mesh
(:func:`closest_points_on_mesh`).

**Surface coordinates** (:meth:`Stroke.planar`, :meth:`Stroke.unrolled`). The 3-D path is
mapped to 2-D coordinates (u, v) [m] on the surface, seen from outside: v "up" (the projection
of the ``up`` direction, by default the link's z axis), u to the right, u × v = n the outward
normal. ``planar`` fits a tangent plane through the path's centroid by PCA (the normal is the
direction of least variance; for a nearly straight stroke, which does not fix a plane, or a
PCA normal more than 60° from the ``outward`` hint, the hint orthogonalized against the
stroke's main direction); the normal's sign comes from ``outward`` (default: the mesh normal
under the path, :func:`outward_normal`, when the stroke was built with the link's mesh, else
the direction from the link origin to the centroid, which fails where the origin is not
inside the link: on panda_link5's forearm 30 % of the letters come out mirrored).
``unrolled`` maps onto a cylinder of given axis (the Panda's links are roughly cylinders): v
the coordinate along the axis, u = R·θ the arc length around it (R the mean radial distance
of the path).

**Virtual buttons** (:class:`VirtualButton`, :class:`ButtonPanel`). A button is the part of a
link's surface within ``radius`` [m] of a centre (link frame). It is pressed when the contact
has been on it (the nearest button within its radius) with a force ≥ ``min_force`` for
``press_time`` [s] (debounce) and released when the contact has left ``release_radius``, the
force has dropped under ``release_force`` or the contact has ended, for ``release_time`` [s].
A force that stays under ``min_force`` never presses.

**Recognition** (:class:`StrokeClassifier`), in the spirit of the $1 unistroke recognizer
(Wobbrock, Wilson and Li, UIST 2007): the 2-D stroke is resampled to ``n_points`` points
equidistant along its length, optionally rotated so that its indicative angle (centroid to
first point) is zero, scaled into a unit box (uniformly for a one-dimensional stroke, whose
short side is under ``one_d_ratio`` of its long one, as in the $N recognizer; per axis
otherwise), translated to put its centroid at the origin, and compared with every template
by the mean distance between corresponding points (with rotation invariance: minimized over
±45° by golden-section search). The nearest template wins unless its mean distance exceeds
``max_distance`` (unit-box units), in which case the stroke is rejected (label ``None``).
Built in: lines ``right``, ``left``, ``up``, ``down`` and the shapes ``O`` (a circle, also a
0: from the top, anticlockwise), ``C``, ``L``, ``V``, ``Z``, ``N``, ``M``, ``W``, ``S`` and
``3``, each drawn as a person usually draws it; :meth:`StrokeClassifier.add_template` adds
user templates (several per label allowed). Orientation matters by default (an ``up`` line is
not a ``down`` one), which is why the surface coordinates are oriented by ``up``.

Units: SI throughout (t [s], points [m], forces [N]); classifier distances in unit-box units.

Modules: :mod:`.samples` (one checked sample), :mod:`.paths` (the path filters),
:mod:`.strokes`, :mod:`.buttons`, :mod:`.recognition`; the mesh queries
(:func:`closest_points_on_mesh`, :func:`outward_normal`) are
:mod:`forcesense.robot.meshes`'s, re-exported here.
"""

from __future__ import annotations

from forcesense.robot.meshes import closest_points_on_mesh, outward_normal
from forcesense.sensorless.touch.buttons import ButtonEvent, ButtonPanel, VirtualButton
from forcesense.sensorless.touch.recognition import (
    BUILTIN_TEMPLATES,
    StrokeClassifier,
    StrokeMatch,
)
from forcesense.sensorless.touch.samples import sample_from_localization
from forcesense.sensorless.touch.strokes import Stroke, StrokeRecorder, SurfaceStroke

__all__ = [
    "BUILTIN_TEMPLATES",
    "ButtonEvent",
    "ButtonPanel",
    "Stroke",
    "StrokeClassifier",
    "StrokeMatch",
    "StrokeRecorder",
    "SurfaceStroke",
    "VirtualButton",
    "closest_points_on_mesh",
    "outward_normal",
    "sample_from_localization",
]
