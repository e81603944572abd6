"""A PNG of a touch on one link: its mesh, true and estimated contact points, the stroke.

:func:`write_touch_png` draws, in the link's frame, the link's collision mesh (light grey
triangles, matplotlib 3-D), the true contact points (green), the estimated ones (red dots) and
a reconstructed :class:`~forcesense.sensorless.touch.Stroke` as a line (blue): the visual
check of issue 7's touch trajectories. The view is centred on the points drawn (on the whole
mesh when there are none), axes at equal scale, in cm.

Units: points [m] in the link frame (drawn in cm). Needs matplotlib (the ``viz`` extra); it
draws with the Agg canvas and leaves pyplot's global state alone. The file is written
atomically.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._atomic import atomic_write_bytes
from forcesense._validate import FloatArray, as_points
from forcesense.errors import InputError, MissingDependencyError
from forcesense.robot.meshes import outward_normal
from forcesense.sensorless.touch import Stroke

__all__ = ["write_touch_png"]

_TRUE_COLOR = "#2ca02c"
_EST_COLOR = "#d62728"
_STROKE_COLOR = "#1f77b4"


def _matplotlib() -> Any:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    except ImportError:  # pragma: no cover - exercised without the extra
        raise MissingDependencyError("matplotlib", "viz") from None
    return Figure, FigureCanvasAgg, Poly3DCollection


def write_touch_png(
    path: str | os.PathLike[str],
    robot: Any,
    link: str,
    *,
    true_points: ArrayLike | None = None,
    estimated_points: ArrayLike | None = None,
    stroke: Stroke | ArrayLike | None = None,
    title: str | None = None,
    size: float = 7.0,
    dpi: int = 100,
) -> Path:
    """Draw the link mesh with true / estimated contact points and a stroke into a PNG.

    Args:
        path: the PNG file (folders are created).
        robot: the :class:`~forcesense.robot.model.RobotModel` (loaded with its meshes).
        link: the link drawn; every point is in its frame.
        true_points: (N, 3) or (3,) true contact points [m], link frame.
        estimated_points: (N, 3) or (3,) estimated contact points [m], link frame.
        stroke: a :class:`Stroke` on ``link`` (its :attr:`~Stroke.path` is drawn) or (M, 3)
            path points [m], link frame.
        title: the figure title (default: the link's name).
        size: figure width and height [in], in [2, 30].
        dpi: pixels per inch, an integer in [20, 600].

    Returns:
        The path written.

    Raises:
        InputError: an unknown link or one without a mesh, a stroke of another link, bad size
            or dpi. ShapeError, NonFiniteError: points of the wrong shape or not finite.
        MissingDependencyError: matplotlib is not installed.
    """
    meshes = getattr(robot, "link_meshes", None)
    if meshes is None:
        raise InputError("robot must be a RobotModel loaded with its meshes", field="robot")
    if not isinstance(link, str) or link not in meshes or not len(meshes[link].faces):
        with_mesh = ", ".join(k for k, m in meshes.items() if len(m.faces))
        raise InputError(f"link {link!r} has no collision mesh (links with one: {with_mesh})",
                         field="link")  # fmt: skip
    if isinstance(size, bool) or not (isinstance(size, int | float) and 2.0 <= size <= 30.0):
        raise InputError(f"size must be a number in [2, 30] in, got {size!r}", field="size")
    if isinstance(dpi, bool) or not (isinstance(dpi, int) and 20 <= dpi <= 600):
        raise InputError(f"dpi must be an integer in [20, 600], got {dpi!r}", field="dpi")
    if title is not None and not isinstance(title, str):
        raise InputError(f"title must be a string, got {title!r}", field="title")
    mesh = meshes[link]
    truth = as_points(true_points, "true_points")
    est = as_points(estimated_points, "estimated_points")
    line: FloatArray | None
    if isinstance(stroke, Stroke):
        if stroke.link != link:
            raise InputError(f"the stroke was drawn on {stroke.link!r}, not on {link!r}",
                             field="stroke")  # fmt: skip
        line = np.asarray(stroke.path, dtype=float)
    else:
        line = as_points(stroke, "stroke")
    Figure, FigureCanvasAgg, Poly3DCollection = _matplotlib()

    cm = 100.0
    V = np.asarray(mesh.vertices, dtype=float) * cm
    tri = V[np.asarray(mesh.faces)]
    shown = [P for P in (truth, est, line) if P is not None]
    # equal scale around the points drawn (the whole mesh without any); only the faces near
    # them are drawn (3-D axes do not clip), seen from outside the surface under the points
    box = np.vstack(shown) * cm if shown else V
    lo, hi = box.min(axis=0), box.max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) * 1.3 + 0.5
    if shown:
        near = np.all(np.abs(tri.mean(axis=1) - mid) <= 1.6 * half, axis=1)
        tri = tri[near] if near.any() else tri
        look = outward_normal(mesh, np.vstack(shown)) if shown else None
    else:
        look = None
    fig = Figure(figsize=(size, size), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d", computed_zorder=False)
    coll = Poly3DCollection(tri, facecolor="#d9d9d9", edgecolor="#a0a0a0", linewidth=0.3,
                            alpha=0.5, zorder=1)  # fmt: skip
    ax.add_collection3d(coll)
    if est is not None:
        ax.scatter(*(est * cm).T, color=_EST_COLOR, s=2, alpha=0.25, depthshade=False,
                   label="estimated contact", zorder=2)  # fmt: skip
    if truth is not None:
        ax.plot(*(truth * cm).T, color=_TRUE_COLOR, lw=2.5, label="true contact", zorder=3)
    if line is not None:
        ax.plot(*(line * cm).T, color=_STROKE_COLOR, lw=1.5, label="reconstructed stroke",
                zorder=4)  # fmt: skip
    if look is not None:
        elev = float(np.degrees(np.arcsin(np.clip(look[2], -1.0, 1.0))))
        ax.view_init(elev=elev, azim=float(np.degrees(np.arctan2(look[1], look[0]))))
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid, strict=True):
        setter(c - half, c + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    for setter, name in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), "xyz", strict=True):
        setter(f"{name} [cm]", fontsize=8)
    ax.tick_params(labelsize=7)
    if shown:
        ax.legend(fontsize=8, loc="upper left")
    ax.set_title(link if title is None else title, fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return atomic_write_bytes(path, buf.getvalue())
