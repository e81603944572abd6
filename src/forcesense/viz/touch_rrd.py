"""A touch on one link, in one Rerun file: :func:`write_touch_rrd` (companion of the PNG).

The ``.rrd`` file holds, in the LINK's frame (metres; the viewer's z is up), at the entity
paths of :data:`TOUCH_ENTITY_PATHS`:

* ``link/mesh``: the link's collision mesh (``Mesh3D``, static, link frame, with area-weighted
  vertex normals), as :func:`~forcesense.viz.write_rrd` draws it;
* ``link/contacts/true``: the true contact points (``Points3D``, green);
* ``link/contacts/estimated``: the estimated contact points (``Points3D``, red). With ``t``
  (N,) [s] both are time series on the ``time`` timeline (one point per row, row i at t[i],
  as a duration); without it, one static row holding every point;
* ``link/stroke``: the reconstructed stroke (a :class:`~forcesense.sensorless.touch.Stroke`'s
  :attr:`~forcesense.sensorless.touch.strokes.Stroke.path`, or (M, 3) points) as one static
  ``LineStrips3D`` (blue);
* ``link/buttons/<name>``: each :class:`~forcesense.sensorless.touch.VirtualButton` (static):
  its centre (``Points3D``) and the outline of its press region, the circle of its
  ``radius`` about the centre in the plane tangent to the mesh there (``LineStrips3D``, closed,
  64 segments), both labelled with its name (the name escaped as one entity-path part).

Units: points [m] in the link frame, times [s]. The file is written to a temporary name beside
``path`` and renamed when complete: a failure leaves no partial file (and any previous file
intact). Needs ``rerun-sdk`` (the ``viz`` extra). Open it with ``rerun FILE.rrd``, or read it
back with ``rerun.chunk.RrdReader(FILE).stream()``.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, as_points, same_length
from forcesense.errors import InputError, ShapeError
from forcesense.robot.meshes import LinkMesh, outward_normal
from forcesense.robot.model import RobotModel
from forcesense.sensorless.touch.buttons import VirtualButton
from forcesense.sensorless.touch.strokes import Stroke
from forcesense.viz.rerun_io import RrdWriter as _Writer
from forcesense.viz.rerun_io import load_rerun as _rerun
from forcesense.viz.rerun_io import rrd_stream as _rrd_stream
from forcesense.viz.rerun_io import vertex_normals as _vertex_normals

__all__ = ["TOUCH_ENTITY_PATHS", "write_touch_rrd"]

TOUCH_ENTITY_PATHS: Mapping[str, str] = MappingProxyType(
    {
        "root": "link",
        "mesh": "link/mesh",
        "true_points": "link/contacts/true",
        "estimated_points": "link/contacts/estimated",
        "stroke": "link/stroke",
        "buttons": "link/buttons",
    }
)
_MESH_COLOR = (205, 208, 215, 255)
_TRUE_COLOR = (40, 170, 60, 255)
_EST_COLOR = (215, 40, 40, 255)
_STROKE_COLOR = (30, 110, 230, 255)
_BUTTON_COLOR = (240, 160, 20, 255)
_POINT_RADIUS = 0.002  # [m]
_LINE_RADIUS = 0.001  # [m]
_CIRCLE_SEGMENTS = 64


def _times(t: ArrayLike | None) -> FloatArray | None:
    if t is None:
        return None
    T = as_float_array(t, "t", ndim=1)
    if len(T) == 0:
        raise ShapeError("t must hold at least one time [s], got none", field="t")
    if np.any(np.diff(T) <= 0):
        raise InputError("t must be strictly increasing [s]", field="t")
    return T


def _stroke_path(stroke: Stroke | ArrayLike | None, link: str) -> FloatArray | None:
    if isinstance(stroke, Stroke):
        if stroke.link != link:
            raise InputError(f"the stroke was drawn on {stroke.link!r}, not on {link!r}",
                             field="stroke")  # fmt: skip
        return as_points(stroke.path, "stroke")
    return as_points(stroke, "stroke")


def _buttons(
    buttons: VirtualButton | Iterable[VirtualButton] | None, link: str
) -> list[VirtualButton]:
    if buttons is None:
        return []
    bs = [buttons] if isinstance(buttons, VirtualButton) else list(buttons)
    for b in bs:
        if not isinstance(b, VirtualButton):
            raise InputError(f"buttons must be VirtualButton s, got {type(b).__name__}",
                             field="buttons")  # fmt: skip
        if b.link != link:
            raise InputError(f"button {b.name!r} is on {b.link!r}, not on {link!r}",
                             field="buttons")  # fmt: skip
    names = [b.name for b in bs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"duplicate button names: {', '.join(dup)}", field="buttons")
    return bs


def _button_outline(mesh: LinkMesh, button: VirtualButton) -> FloatArray:
    """(65, 3) closed circle of the button's radius about its centre, tangent to the mesh [m]."""
    c = np.asarray(button.center_in_link, dtype=np.float64)
    n = outward_normal(mesh, c[None, :])
    a = np.eye(3)[int(np.argmin(np.abs(n)))]  # the axis least along n
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    th = np.linspace(0.0, 2.0 * np.pi, _CIRCLE_SEGMENTS + 1)
    ring = c + button.radius * (np.cos(th)[:, None] * u + np.sin(th)[:, None] * v)
    ring[-1] = ring[0]
    return np.asarray(ring)


def write_touch_rrd(
    path: str | os.PathLike[str],
    robot: RobotModel,
    link: str,
    *,
    t: ArrayLike | None = None,
    true_points: ArrayLike | None = None,
    estimated_points: ArrayLike | None = None,
    stroke: Stroke | ArrayLike | None = None,
    buttons: VirtualButton | Iterable[VirtualButton] | None = None,
    title: str | None = None,
) -> Path:
    """Write a touch on ``link`` (mesh, contact points, stroke, buttons) as a ``.rrd`` file.

    See the module docstring for what the file holds and where; everything is in the link
    frame [m].

    Args:
        path: the ``.rrd`` file (folders are created).
        robot: the :class:`~forcesense.robot.model.RobotModel` (loaded with its meshes).
        link: the link shown; every point is in its frame.
        t: (N,) strictly increasing times [s] of the points: then ``true_points`` and
            ``estimated_points`` (those given) must have N rows and are written as time series
            on the ``time`` timeline; None: the points are static.
        true_points: (N, 3) or (3,) true contact points [m], link frame.
        estimated_points: (N, 3) or (3,) estimated contact points [m], link frame.
        stroke: a :class:`~forcesense.sensorless.touch.Stroke` on ``link`` (its ``path`` is
            drawn) or (M, 3) path points [m], link frame.
        buttons: a :class:`~forcesense.sensorless.touch.VirtualButton` or several, on
            ``link``, with distinct names.
        title: the recording's name shown in the viewer (default: ``"touch on <link>"``).

    Returns:
        The path written.

    Raises:
        InputError: an unknown link or one without a mesh (the message names the links with
            one), a stroke or button of another link, duplicate button names, ``t`` not
            increasing or given without points, a title that is not a string.
        ShapeError, NonFiniteError: points or times of the wrong shape, lengths that differ
            from ``t``'s, values not finite.
        MissingDependencyError: rerun-sdk is not installed. ForcesenseError: Rerun is
            disabled (``RERUN=off``).
    """
    rr = _rerun()
    if not isinstance(robot, RobotModel):
        raise InputError(f"robot must be a RobotModel, got {type(robot).__name__}", field="robot")
    meshes = robot.link_meshes
    if not isinstance(link, str) or link not in meshes or not len(meshes[link].faces):
        with_mesh = ", ".join(k for k, m in meshes.items() if len(m.faces))
        raise InputError(f"link {link!r} has no collision mesh (links with one: {with_mesh})",
                         field="link")  # fmt: skip
    if title is not None and not isinstance(title, str):
        raise InputError(f"title must be a string, got {title!r}", field="title")
    mesh = meshes[link]
    T = _times(t)
    truth = as_points(true_points, "true_points")
    est = as_points(estimated_points, "estimated_points")
    if T is not None:
        if truth is None and est is None:
            raise InputError("t was given without true_points or estimated_points", field="t")
        for P, name in ((truth, "true_points"), (est, "estimated_points")):
            if P is not None:
                same_length(T, "t", P, name)
    line = _stroke_path(stroke, link)
    bs = _buttons(buttons, link)
    outlines = [_button_outline(mesh, b) for b in bs]

    target = Path(path)
    with _rrd_stream(rr, target) as stream:
        w = _Writer(rr, stream, np.zeros(0) if T is None else T)
        stream.send_recording_name(f"touch on {link}" if title is None else title)
        _write_touch(w, mesh, T, truth, est, line, bs, outlines)
    return target


def _write_touch(
    w: _Writer,
    mesh: LinkMesh,
    T: FloatArray | None,
    truth: FloatArray | None,
    est: FloatArray | None,
    line: FloatArray | None,
    buttons: list[VirtualButton],
    outlines: list[FloatArray],
) -> None:
    rr = w.rr
    w.static(TOUCH_ENTITY_PATHS["root"], rr.ViewCoordinates.RIGHT_HAND_Z_UP)
    V = np.asarray(mesh.vertices)
    F = np.asarray(mesh.faces)
    w.static(TOUCH_ENTITY_PATHS["mesh"], rr.Mesh3D(
        vertex_positions=V.astype(np.float32), triangle_indices=F.astype(np.uint32),
        vertex_normals=_vertex_normals(V, F).astype(np.float32), albedo_factor=_MESH_COLOR,
    ))  # fmt: skip
    for P, key, color in ((truth, "true_points", _TRUE_COLOR),
                          (est, "estimated_points", _EST_COLOR)):  # fmt: skip
        if P is None:
            continue
        n = len(P)
        radii = np.full(n, _POINT_RADIUS, dtype=np.float32)
        colors = np.tile(np.array(color, dtype=np.uint8), (n, 1))
        if T is None:
            w.static(TOUCH_ENTITY_PATHS[key], rr.Points3D(P, radii=radii, colors=colors))
        else:
            cols = rr.Points3D.columns(positions=P, radii=radii, colors=colors)
            w.columns(TOUCH_ENTITY_PATHS[key], None, cols.partition(np.ones(n, dtype=np.int64)))
    if line is not None:
        w.static(TOUCH_ENTITY_PATHS["stroke"], rr.LineStrips3D(
            [line], radii=_LINE_RADIUS, colors=_STROKE_COLOR, labels="stroke"))  # fmt: skip
    for b, ring in zip(buttons, outlines, strict=True):
        entity = f"{TOUCH_ENTITY_PATHS['buttons']}/{rr.escape_entity_path_part(b.name)}"
        w.static(entity, rr.Points3D(
            np.asarray(b.center_in_link)[None, :], radii=_POINT_RADIUS, colors=_BUTTON_COLOR,
            labels=b.name))  # fmt: skip
        w.static(entity, rr.LineStrips3D([ring], radii=_LINE_RADIUS, colors=_BUTTON_COLOR,
                                         labels=b.name))  # fmt: skip
