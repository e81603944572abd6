"""Strokes on a link's surface: recording, smoothing, resampling, flattening (see :mod:`.gestures`).

Units: SI (t [s], points [m], forces [N]).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import InputError
from forcesense.robot.meshes import LinkMesh

if TYPE_CHECKING:
    from forcesense.sensorless.contact.localization import ContactLocalization

__all__ = [
    "Stroke",
    "StrokeRecorder",
    "SurfaceStroke",
    "closest_points_on_mesh",
    "outward_normal",
    "sample_from_localization",
]


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _unit(v: ArrayLike, name: str) -> FloatArray:
    a = as_float_array(v, name, shape=(3,))
    n = float(np.linalg.norm(a))
    if n < 1e-12:
        raise InputError(f"{name} must be a non-zero 3-vector, got {a.tolist()}", field=name)
    return a / n


def _check_link(link: object, name: str = "link") -> str:
    if not isinstance(link, str) or not link:
        raise InputError(f"{name} must be a non-empty link name, got {link!r}", field=name)
    return link


def _time(t: object, last: float | None, name: str = "t") -> float:
    try:
        v = float(t)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number [s], got {t!r}", field=name) from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {v}", field=name)
    if last is not None and v <= last:
        raise InputError(
            f"{name} must increase from sample to sample: got {v} after {last} [s]", field=name
        )
    return v


def _point_or_none(p: ArrayLike | None) -> FloatArray | None:
    """The point as a (3,) array, or None when absent or not finite (treated as no contact)."""
    if p is None:
        return None
    a = as_float_array(p, "point_in_link", shape=(3,), finite=False)
    return a if bool(np.all(np.isfinite(a))) else None


def _force(f: object) -> float:
    try:
        v = float(f)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputError(f"force must be a number [N], got {f!r}", field="force") from None
    if math.isnan(v):
        return 0.0  # an unknown force counts as no force
    if v < 0:
        raise InputError(f"force is a magnitude and must be ≥ 0 [N], got {v}", field="force")
    return v


# --------------------------------------------------------------------------- mesh helpers


def closest_points_on_mesh(mesh: LinkMesh, points: ArrayLike) -> tuple[FloatArray, np.ndarray]:
    """The closest point on ``mesh`` to each of ``points`` (link frame [m]) and its face index.

    Brute force over all triangles (vectorized; fine for the few hundred faces of a
    collision mesh): per triangle, the projection on its plane when it falls inside, else the
    nearest point of its three edges.

    Raises:
        InputError: an empty mesh; points not of shape (3,) or (N, 3), or not finite.
    """
    P = as_float_array(points, "points", ndim=(1, 2))
    single = P.ndim == 1
    P = P.reshape(-1, 3) if P.shape[-1] == 3 else P
    if P.ndim != 2 or P.shape[1] != 3:
        raise InputError(f"points must have shape (3,) or (N, 3), got {P.shape}", field="points")
    if not len(mesh.faces):
        raise InputError(f"link {mesh.link} has an empty mesh", field="mesh")
    V, F = mesh.vertices, np.asarray(mesh.faces)
    a = V[F[:, 0]]
    e0, e1 = V[F[:, 1]] - a, V[F[:, 2]] - a
    d00, d01, d11 = (np.einsum("fj,fj->f", p, q) for p, q in ((e0, e0), (e0, e1), (e1, e1)))
    d22 = d00 - 2 * d01 + d11
    den = d00 * d11 - d01 * d01
    ok = den > 1e-12 * np.maximum(d00 * d11, 1e-300)  # degenerate faces: only their edges
    safe = np.where(ok, den, 1.0)
    aa = np.einsum("fj,fj->f", a, a)
    ae0, ae1 = np.einsum("fj,fj->f", a, e0), np.einsum("fj,fj->f", a, e1)
    out = np.empty_like(P)
    face = np.empty(len(P), dtype=np.int64)
    for s in range(0, len(P), 512):
        x = P[s : s + 512]
        vv = np.einsum("kj,kj->k", x, x)[:, None] - 2 * x @ a.T + aa  # |x − a|²
        v0 = x @ e0.T - ae0  # (x − a)·e0
        v1 = x @ e1.T - ae1
        beta = (d11 * v0 - d01 * v1) / safe
        gamma = (d00 * v1 - d01 * v0) / safe
        inside = ok & (beta >= 0) & (gamma >= 0) & (beta + gamma <= 1)
        # squared distance to the plane point a + β·e0 + γ·e1 (inside) or to the three edges
        dp = vv - beta * v0 - gamma * v1
        best = np.where(inside, dp, np.inf)
        kind = np.zeros(best.shape, dtype=np.int8)
        par = np.zeros(best.shape)
        w2 = v1 - v0 - d01 + d00  # (x − b)·(c − b)
        ww = vv - 2 * v0 + d00  # |x − b|²
        for code, dot, ee, base in ((1, v0, d00, vv), (2, v1, d11, vv), (3, w2, d22, ww)):
            t = np.clip(dot / np.maximum(ee, 1e-30), 0.0, 1.0)
            dq = base - 2 * t * dot + t * t * ee
            better = dq < best
            best = np.where(better, dq, best)
            kind = np.where(better, code, kind)
            par = np.where(better, t, par)
        j = np.argmin(best, axis=1)
        r = np.arange(len(x))
        kj, tj, fa, f0, f1 = kind[r, j], par[r, j], a[j], e0[j], e1[j]
        q = fa + beta[r, j, None] * f0 + gamma[r, j, None] * f1
        q = np.where((kj == 1)[:, None], fa + tj[:, None] * f0, q)
        q = np.where((kj == 2)[:, None], fa + tj[:, None] * f1, q)
        q = np.where((kj == 3)[:, None], fa + f0 + tj[:, None] * (f1 - f0), q)
        out[s : s + 512] = q
        face[s : s + 512] = j
    if single:
        return out[0], face[:1]
    return out, face


def outward_normal(mesh: LinkMesh, points: ArrayLike) -> FloatArray:
    """The mean outward normal (link frame, unit) of the faces closest to ``points``.

    A good ``outward`` hint for :meth:`Stroke.planar` where the link origin is not inside the
    link.

    Raises:
        InputError: as :func:`closest_points_on_mesh`; normals that cancel out.
    """
    _, face = closest_points_on_mesh(mesh, points)
    n = np.asarray(mesh.normals)[face].sum(axis=0)
    norm = float(np.linalg.norm(n))
    if norm < 1e-9:
        raise InputError(
            "the closest faces' normals cancel out; no outward direction", field="points"
        )
    return n / norm


def sample_from_localization(
    loc: ContactLocalization, t: float | None = None
) -> tuple[float, str, FloatArray, float, bool]:
    """One (t, link, point_in_link, force, contact) sample from a localizer's answer.

    For :meth:`StrokeRecorder.update` and :meth:`ButtonPanel.update` (``*sample``): the force
    is |``force_in_world``| [N], the contact flag ``loc.valid``.

    Args:
        loc: a :class:`~forcesense.sensorless.contact.localization.ContactLocalization` (or anything
            with its ``link``, ``point_in_link``, ``force_in_world``, ``valid``, ``t``).
        t: the time [s]; default ``loc.t``.

    Raises:
        InputError: no time given and ``loc.t`` is None.
    """
    tt = loc.t if t is None else t
    if tt is None:
        raise InputError("the localization has no time; pass t", field="t")
    f = float(np.linalg.norm(np.asarray(loc.force_in_world, dtype=float)))
    p = np.asarray(loc.point_in_link, dtype=float)
    return float(tt), loc.link, p, f, bool(loc.valid)


# --------------------------------------------------------------------------- strokes


def _running_median(x: FloatArray, window: int) -> FloatArray:
    if window <= 1 or len(x) < 3:
        return x.copy()
    h = min(window // 2, (len(x) - 1) // 2)
    if h < 1:
        return x.copy()
    pad = np.concatenate([np.repeat(x[:1], h, 0), x, np.repeat(x[-1:], h, 0)])
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * h + 1, axis=0)  # (n, 3, w)
    med = np.median(win, axis=-1)
    # the ends: shrink the window symmetrically so the first/last points stay unbiased
    for i in range(h):
        med[i] = np.median(x[: 2 * i + 1], axis=0)
        med[-1 - i] = np.median(x[len(x) - 2 * i - 1 :], axis=0)
    return med


def _local_linear(t: FloatArray, x: FloatArray, bandwidth: float,
                  weights: FloatArray | None = None) -> FloatArray:  # fmt: skip
    """Gaussian-kernel local-linear regression of x(t) evaluated at the sample times."""
    if bandwidth <= 0 or len(t) < 3:
        return x.copy()
    out = np.empty_like(x)
    for s in range(0, len(t), 512):
        dt = t[None, :] - t[s : s + 512, None]  # (k, n)
        w = np.exp(-0.5 * (dt / bandwidth) ** 2)
        if weights is not None:
            w = w * weights[None, :]
        s0 = w.sum(1)
        s1 = (w * dt).sum(1)
        s2 = (w * dt * dt).sum(1)
        wx = w @ x
        wtx = (w * dt) @ x
        det = s0 * s2 - s1 * s1
        good = det > 1e-12 * np.maximum(s0 * s2, 1e-300)
        lin = (s2[:, None] * wx - s1[:, None] * wtx) / np.where(good, det, 1.0)[:, None]
        out[s : s + 512] = np.where(good[:, None], lin, wx / np.maximum(s0, 1e-300)[:, None])
    return out


def _robust_smooth(t: FloatArray, x: FloatArray, bandwidth: float, iterations: int) -> FloatArray:
    """Local-linear smoothing with bisquare robustness iterations (Cleveland's LOWESS).

    After each pass, a sample whose distance from the smoothed path exceeds 4.685 robust
    standard deviations (s = 1.4826 × the median distance, at least 0.1 mm) gets weight 0,
    nearer ones (1 − u²)², u the distance over that bound; the smoother is rerun with these
    weights, so bursts of wrong points (a tracker briefly on another near-equal fit) stop
    dragging the path.
    """
    S = _local_linear(t, x, bandwidth)
    if bandwidth <= 0 or len(t) < 3:
        return S
    for _ in range(iterations):
        r = np.linalg.norm(x - S, axis=1)
        bound = 4.685 * max(1.4826 * float(np.median(r)), 1e-4)
        u = np.minimum(r / bound, 1.0)
        S = _local_linear(t, x, bandwidth, (1.0 - u * u) ** 2 + 1e-12)
    return S


def _resample_by_length(P: FloatArray, spacing: float | None, n: int | None = None) -> FloatArray:
    """Points equidistant along the polyline P (every ``spacing`` or ``n`` in all)."""
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    L = float(s[-1])
    if L <= 0:
        return np.repeat(P[:1], n or 1, 0)
    if n is None:
        n = max(2, math.ceil(L / (spacing or 1.0)) + 1)
    keep = np.concatenate([[True], seg > 0])
    s, Q = s[keep], P[keep]
    si = np.linspace(0.0, L, n)
    return np.stack([np.interp(si, s, Q[:, k]) for k in range(P.shape[1])], axis=1)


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
        _check_link(link)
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
        S = _robust_smooth(T, _running_median(P, median_window), bw, robust_iterations)
        if mesh is not None:
            S = closest_points_on_mesh(mesh, S)[0]
        path = _resample_by_length(S, sp)
        out = None if mesh is None else _ro(outward_normal(mesh, path))
        return cls(link, _ro(T), _ro(P), _ro(Fv), _ro(S), _ro(path), sp, out)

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
        return SurfaceStroke(_ro(uv), "plane", _ro(c), _ro(np.stack([eu, ev, n])), 0.0, self.link)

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
            _ro(uv), "cylinder", _ro(a0 + hm * ev), _ro(np.stack([eu, ev, n])), radius, self.link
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
        tt = _time(t, self._last_t)
        self._last_t = tt
        p = _point_or_none(point_in_link)
        f = _force(force)
        if link is not None:
            _check_link(link)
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
