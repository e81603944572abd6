"""Strokes on a link's surface: recording, smoothing, resampling, flattening (:mod:`.touch`).

The samples' checks are :mod:`.samples`, the path filters :mod:`.paths` and the mesh queries
(snapping, outward normal) :mod:`forcesense.robot.meshes`. Units: SI (t [s], points [m],
forces [N]).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from forcesense._moved import renamed_names
from forcesense._validate import FloatArray, as_float_array, positive, readonly
from forcesense.errors import InputError
from forcesense.robot.meshes import LinkMesh, closest_points_on_mesh, outward_normal
from forcesense.sensorless.touch.paths import resample_by_length, robust_smooth, running_median
from forcesense.sensorless.touch.samples import (
    check_link,
    contact_force,
    contact_point,
    sample_time,
)

__all__ = ["Stroke", "StrokeRecorder", "SurfaceStroke"]

# names that moved to other modules in 0.2.0
_MOVED = {
    "sample_from_localization": "forcesense.sensorless.touch.samples.sample_from_localization",
}

__getattr__ = renamed_names(__name__, _MOVED)


def _unit(v: ArrayLike, name: str) -> FloatArray:
    a = as_float_array(v, name, shape=(3,))
    n = float(np.linalg.norm(a))
    if n < 1e-12:
        raise InputError(f"{name} must be a non-zero 3-vector, got {a.tolist()}", field=name)
    return a / n


@dataclass(frozen=True, eq=False)
class SurfaceStroke:
    """A stroke in 2-D surface coordinates (read-only arrays).

    Attributes:
        uv: (M, 2) coordinates [m]: u to the right, v up, seen from outside the link.
        kind: ``"plane"`` or ``"cylinder"``.
        origin: (3,) link-frame point the coordinates are relative to [m] (the path's centroid
            for a plane; a point on the axis for a cylinder, at the stroke's mean height).
        axes: (3, 3) rows e_u, e_v, n (unit, link frame). For a cylinder e_v is the axis, n the
            radial direction at the stroke's mean angle and e_u = e_v × n.
        radius: the cylinder radius [m] (0 for a plane).
        link: the link.
    """

    uv: FloatArray
    kind: Literal["plane", "cylinder"]
    origin: FloatArray
    axes: FloatArray
    radius: float
    link: str

    def to_link(self, uv: ArrayLike | None = None) -> FloatArray:
        """Map surface coordinates (default: :attr:`uv`) back to link-frame points [m]."""
        q = self.uv if uv is None else as_float_array(uv, "uv", ndim=2)
        if q.shape[1] != 2:
            raise InputError(f"uv must have shape (N, 2), got {q.shape}", field="uv")
        eu, ev, n = self.axes
        if self.kind == "plane":
            return self.origin + q[:, :1] * eu + q[:, 1:] * ev
        th = q[:, 0] / self.radius
        radial = np.cos(th)[:, None] * n + np.sin(th)[:, None] * eu
        return self.origin + q[:, 1:] * ev + self.radius * radial


@dataclass(frozen=True, eq=False)
class Stroke:
    """One finger stroke on a link (read-only arrays; link frame, SI units).

    Attributes:
        link: the link the stroke was drawn on.
        t: (N,) sample times [s].
        raw_points: (N, 3) contact points as given [m].
        forces: (N,) force magnitudes [N].
        points: (N, 3) smoothed points at the sample times [m].
        path: (M, 3) the smoothed path resampled every ``spacing`` along its length [m].
        spacing: the resampling step [m].
        outward: (3,) the mean outward normal of the mesh under the path (link frame), when
            the stroke was built with its link's mesh; :meth:`planar` uses it by default.
    """

    link: str
    t: FloatArray
    raw_points: FloatArray
    forces: FloatArray
    points: FloatArray
    path: FloatArray
    spacing: float
    outward: FloatArray | None = None

    @classmethod
    def from_samples(
        cls,
        link: str,
        t: ArrayLike,
        points: ArrayLike,
        forces: ArrayLike | None = None,
        *,
        median_window: int = 5,
        smoothing_time: float = 0.05,
        robust_iterations: int = 2,
        spacing: float = 0.002,
        mesh: LinkMesh | None = None,
    ) -> Stroke:
        """Build a stroke from its samples: median filter, low-pass, arc-length resampling.

        Args:
            link: the link.
            t: (N,) strictly increasing times [s], N ≥ 2.
            points: (N, 3) contact points, link frame [m].
            forces: (N,) force magnitudes [N] (default: zeros).
            median_window: samples in the running median (odd, ≥ 1; 1: none).
            smoothing_time: bandwidth of the Gaussian local-linear smoother [s] (0: none).
            robust_iterations: bisquare reweighting passes of the smoother against bursts
                of wrong points (0: plain local-linear), 0–10.
            spacing: arc-length resampling step [m].
            mesh: the link's mesh; when given, the smoothed points are snapped onto it and
                :attr:`outward` is set.

        Raises:
            InputError: bad shapes, non-finite values, times not increasing, bad parameters.
        """
        check_link(link)
        T = as_float_array(t, "t", ndim=1)
        P = as_float_array(points, "points", shape=(len(T), 3))
        Fv = (
            np.zeros(len(T))
            if forces is None
            else as_float_array(forces, "forces", shape=(len(T),))
        )
        if len(T) < 2:
            raise InputError(f"a stroke needs at least 2 samples, got {len(T)}", field="t")
        if np.any(np.diff(T) <= 0):
            raise InputError("t must be strictly increasing", field="t")
        if not isinstance(median_window, int) or median_window < 1 or median_window % 2 == 0:
            raise InputError(
                f"median_window must be an odd integer ≥ 1, got {median_window!r}",
                field="median_window",
            )
        bw = positive(smoothing_time, "smoothing_time", allow_zero=True, unit="s")
        if isinstance(robust_iterations, bool) or not (
            isinstance(robust_iterations, int) and 0 <= robust_iterations <= 10
        ):
            raise InputError(
                f"robust_iterations must be an integer in [0, 10], got {robust_iterations!r}",
                field="robust_iterations",
            )
        sp = positive(spacing, "spacing", unit="m")
        S = robust_smooth(T, running_median(P, median_window), bw, robust_iterations)
        if mesh is not None:
            S = closest_points_on_mesh(mesh, S)[0]
        path = resample_by_length(S, sp)
        out = None if mesh is None else readonly(outward_normal(mesh, path))
        return cls(
            link, readonly(T), readonly(P), readonly(Fv), readonly(S), readonly(path), sp, out
        )

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def length(self) -> float:
        """Length of the smoothed path [m]."""
        return float(np.linalg.norm(np.diff(self.path, axis=0), axis=1).sum())

    def _up(self, up: ArrayLike | None, n: FloatArray) -> FloatArray:
        cands = [_unit(up, "up")] if up is not None else [np.eye(3)[2], np.eye(3)[0]]
        for u in cands:
            v = u - (u @ n) * n
            if np.linalg.norm(v) > 0.2:
                return v / np.linalg.norm(v)
        raise InputError(
            "up is (nearly) parallel to the surface normal; give another up", field="up"
        )

    def planar(
        self, *, outward: ArrayLike | None = None, up: ArrayLike | None = None
    ) -> SurfaceStroke:
        """The path in a tangent plane fitted by PCA, seen from outside (see the module doc).

        Args:
            outward: a direction pointing out of the surface near the stroke (link frame);
                default: :attr:`outward` if known (stroke built with the mesh), else from
                the link origin to the path's centroid.
            up: the direction that is "up" for the drawing (link frame); default: the link's
                z axis (its x axis if z is along the normal).

        Raises:
            InputError: a zero hint; ``up`` along the normal.
        """
        P = self.path
        c = P.mean(axis=0)
        if outward is None and self.outward is not None:
            o = self.outward
        elif outward is not None:
            o = _unit(outward, "outward")
        else:
            o = c / np.linalg.norm(c) if np.linalg.norm(c) > 1e-9 else np.eye(3)[2]
        X = P - c
        w, V = np.linalg.eigh(X.T @ X / max(len(P), 1))
        main = V[:, 2]
        n = V[:, 0]
        planar_enough = w[1] > 0.01 * w[2] and w[2] > 0
        if not planar_enough or abs(float(n @ o)) < 0.5:
            m = main if w[2] > 0 else np.zeros(3)
            n = o - (o @ m) * m
            if np.linalg.norm(n) < 1e-6:  # the stroke runs along the hint: any normal
                n = np.cross(m, np.eye(3)[int(np.argmin(np.abs(m)))])
            n = n / np.linalg.norm(n)
        if n @ o < 0:
            n = -n
        ev = self._up(up, n)
        eu = np.cross(ev, n)
        uv = np.stack([X @ eu, X @ ev], axis=1)
        axes = readonly(np.stack([eu, ev, n]))
        return SurfaceStroke(readonly(uv), "plane", readonly(c), axes, 0.0, self.link)

    def unrolled(
        self, axis_point: ArrayLike = (0.0, 0.0, 0.0), axis_direction: ArrayLike = (0.0, 0.0, 1.0)
    ) -> SurfaceStroke:
        """The path on a cylinder about the given axis, unrolled (see the module doc).

        Args:
            axis_point: a point on the cylinder's axis, link frame [m].
            axis_direction: the axis direction, link frame; it is "up" in the result.

        Raises:
            InputError: a zero direction; a path on the axis itself.
        """
        a0 = as_float_array(axis_point, "axis_point", shape=(3,))
        ev = _unit(axis_direction, "axis_direction")
        X = self.path - a0
        h = X @ ev
        R = X - h[:, None] * ev
        r = np.linalg.norm(R, axis=1)
        radius = float(r.mean())
        mean_dir = R.sum(axis=0)
        if radius < 1e-6 or np.linalg.norm(mean_dir) < 1e-9:
            raise InputError(
                "the stroke lies on the cylinder's axis (or all around it)", field="axis_point"
            )
        n = mean_dir / np.linalg.norm(mean_dir)
        eu = np.cross(ev, n)
        th = np.arctan2(R @ eu, R @ n)
        th = np.unwrap(th)
        th -= 2 * np.pi * np.round(np.mean(th) / (2 * np.pi))
        hm = float(h.mean())
        uv = np.stack([radius * th, h - hm], axis=1)
        return SurfaceStroke(
            readonly(uv),
            "cylinder",
            readonly(a0 + hm * ev),
            readonly(np.stack([eu, ev, n])),
            radius,
            self.link,
        )


class StrokeRecorder:
    """Cut a stream of contact samples into :class:`Stroke` s (see the module doc).

    Args:
        on_force: force that starts a stroke [N].
        off_force: force under which the contact counts as lost [N] (default 0.6·on_force).
        release_time: how long the contact must stay lost to end the stroke [s].
        min_duration: shorter strokes (taps) are dropped [s].
        median_window, smoothing_time, robust_iterations, spacing, meshes: as
            :meth:`Stroke.from_samples`
            (``meshes``: link name → mesh, to snap each stroke onto its link).
    """

    def __init__(
        self,
        *,
        on_force: float = 2.0,
        off_force: float | None = None,
        release_time: float = 0.05,
        min_duration: float = 0.1,
        median_window: int = 5,
        smoothing_time: float = 0.05,
        robust_iterations: int = 2,
        spacing: float = 0.002,
        meshes: Mapping[str, LinkMesh] | None = None,
    ) -> None:
        self.on_force = positive(on_force, "on_force", unit="N")
        self.off_force = (
            0.6 * self.on_force
            if off_force is None
            else positive(off_force, "off_force", allow_zero=True, unit="N")
        )
        if self.off_force > self.on_force:
            raise InputError(
                f"off_force ({self.off_force} N) must not exceed on_force ({self.on_force} N)",
                field="off_force",
            )
        self.release_time = positive(release_time, "release_time", allow_zero=True, unit="s")
        self.min_duration = positive(min_duration, "min_duration", allow_zero=True, unit="s")
        self._median_window = median_window
        self._smoothing_time = smoothing_time
        self._robust_iterations = robust_iterations
        self._spacing = spacing
        Stroke.from_samples(
            "check",
            [0.0, 1.0],
            np.zeros((2, 3)),
            median_window=median_window,
            smoothing_time=smoothing_time,
            robust_iterations=robust_iterations,
            spacing=spacing,
        )  # validates them
        self.meshes = dict(meshes or {})
        self._last_t: float | None = None
        self._link: str | None = None
        self._buf: list[tuple[float, FloatArray, float]] = []
        self._lost_since: float | None = None

    @property
    def recording(self) -> bool:
        """True while a stroke is in progress."""
        return self._link is not None

    def reset(self) -> None:
        """Drop any stroke in progress and forget the last time."""
        self._last_t, self._link, self._buf, self._lost_since = None, None, [], None

    def _finish(self) -> Stroke | None:
        link, buf = self._link, self._buf
        self._link, self._buf, self._lost_since = None, [], None
        if link is None or len(buf) < 3 or buf[-1][0] - buf[0][0] < self.min_duration:
            return None
        t = np.array([b[0] for b in buf])
        P = np.array([b[1] for b in buf])
        f = np.array([b[2] for b in buf])
        return Stroke.from_samples(
            link,
            t,
            P,
            f,
            mesh=self.meshes.get(link),
            median_window=self._median_window,
            smoothing_time=self._smoothing_time,
            robust_iterations=self._robust_iterations,
            spacing=self._spacing,
        )

    def update(
        self,
        t: float,
        link: str | None,
        point_in_link: ArrayLike | None,
        force: float,
        contact: bool = True,
    ) -> Stroke | None:
        """Feed one sample; return the stroke that this sample completes, if any.

        Args:
            t: time [s], strictly increasing.
            link: the link touched (None: no contact).
            point_in_link: the contact point in that link's frame [m] (None or NaN: no contact).
            force: force magnitude [N] (NaN: no contact).
            contact: the contact flag of the source (e.g. ``ContactLocalization.valid``).
        """
        tt = sample_time(t, self._last_t)
        self._last_t = tt
        p = contact_point(point_in_link)
        f = contact_force(force)
        if link is not None:
            check_link(link)
        touching = bool(contact) and p is not None and link is not None
        done: Stroke | None = None
        if self._link is not None:
            if touching and p is not None and link == self._link and f >= self.off_force:
                self._buf.append((tt, p, f))
                self._lost_since = None
                return None
            if self._lost_since is None:
                self._lost_since = tt
            if tt - self._lost_since < self.release_time:
                return None
            done = self._finish()
        if touching and p is not None and link is not None and f >= self.on_force:
            self._link, self._buf, self._lost_since = link, [(tt, p, f)], None
        return done

    def finish(self) -> Stroke | None:
        """End the stroke in progress (end of data) and return it, if long enough."""
        return self._finish()

    def feed(self, samples: Iterable[Sequence[object]]) -> list[Stroke]:
        """Feed (t, link, point_in_link, force[, contact]) tuples; return the strokes, ended.

        The stroke still in progress at the end is finished too.
        """
        out = []
        for s in samples:
            r = self.update(*s)  # type: ignore[arg-type]
            if r is not None:
                out.append(r)
        last = self.finish()
        if last is not None:
            out.append(last)
        return out
