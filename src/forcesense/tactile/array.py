"""Taxel arrays: geometry, per-frame force, centre of pressure, contacts and the wrench on the link.

A :class:`TaxelArray` holds where the taxels sit on the link they are mounted on (positions,
outward normals, tangents, areas, all in the link frame). An :class:`ArrayProcessor` turns one
frame of pressures [Pa] into a :class:`FrameResult`: the total normal force, the centre of
pressure, the contacts (threshold, then connected components) and the wrench the environment
applies to the link. A :class:`ContactTracker` gives the contacts of a stream of frames
persistent ids and reports onset and release events.

Sign (``docs/conventions.md``): a pressure ``p`` on taxel ``i`` pushes the link inwards, so
the force the environment applies through taxel ``i`` is ``f_i = −p_i·A_i·n_i + A_i·(s1_i·t_i +
s2_i·b_i)``, with ``n`` the outward normal, ``t`` the tangent, ``b = n × t`` and ``s1, s2`` the
shear stresses [Pa] of a three-axis taxel. The wrench is ``[Σ f_i; Σ r_i × f_i]`` about the link
frame's origin. Only taxels in a contact (above the threshold, in a component of at least
``min_taxels`` taxels) enter any sum; everything below the threshold is treated as noise.

Speed: everything that does not depend on the frame (weighted position tables, the wrench
map, the neighbour graph) is computed once in :class:`ArrayProcessor`; a frame costs one
threshold, one labelling, one sort and a few ``reduceat`` sums, with no Python loop over taxels
(``benchmarks/bench_tactile_speed.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.optimize import linear_sum_assignment
from scipy.spatial import cKDTree

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import GeometryError, InputError, NonFiniteError, ShapeError
from forcesense.recording import RecordingError
from forcesense.spatial import check_transform

__all__ = [
    "ArrayProcessor",
    "Contact",
    "ContactEvent",
    "ContactTracker",
    "FrameResult",
    "TaxelArray",
    "process_frame",
]

IntArray = NDArray[np.intp]
_UNIT_TOL = 1e-6


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _unit_rows(v: FloatArray, name: str) -> FloatArray:
    norm = np.linalg.norm(v, axis=1)
    if np.any(norm < 1e-12):
        i = int(np.flatnonzero(norm < 1e-12)[0])
        raise GeometryError(f"{name}[{i}] has zero length; give a direction", field=name)
    return v / norm[:, None]


def _default_tangents(normals: FloatArray) -> FloatArray:
    """Link +x projected on each tangent plane (+y where the normal is nearly along x)."""
    ref = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    return ref - np.sum(ref * normals, axis=1, keepdims=True) * normals


@dataclass(frozen=True, eq=False)
class TaxelArray:
    """Geometry of a taxel array, in the frame of the link it is mounted on.

    Attributes:
        positions: (n, 3) taxel centres [m] in ``frame``.
        normals: (n, 3) unit outward surface normals.
        tangents: (n, 3) unit first tangent axes (orthogonal to the normals); the second
            tangent axis is ``normal × tangent`` (:attr:`bitangents`).
        areas: (n,) taxel areas [m²].
        shape: ``(rows, cols)`` of a regular grid, taxel index ``i = r·cols + c``; ``None`` for
            an arbitrary layout.
        pitch: grid spacing [m], or ``None``.
        frame: name of the link frame the geometry is expressed in.
        neighbour_distance: for an arbitrary layout, taxels closer than this [m] are neighbours
            when contacts are segmented; ``None``: 1.5 × the median nearest-neighbour distance.
    """

    positions: FloatArray
    normals: FloatArray
    tangents: FloatArray
    areas: FloatArray
    shape: tuple[int, int] | None = None
    pitch: float | None = None
    frame: str = "link"
    neighbour_distance: float | None = None

    def __post_init__(self) -> None:
        pos = as_float_array(self.positions, "positions", shape=(None, 3), readonly=True)
        n = pos.shape[0]
        if n < 1:
            raise ShapeError("a taxel array needs at least one taxel", field="positions")
        nrm = as_float_array(self.normals, "normals", shape=(n, 3))
        tan = as_float_array(self.tangents, "tangents", shape=(n, 3))
        area = as_float_array(self.areas, "areas", shape=(n,), readonly=True)
        for name, v in (("normals", nrm), ("tangents", tan)):
            if np.any(np.abs(np.linalg.norm(v, axis=1) - 1.0) > _UNIT_TOL):
                raise GeometryError(f"{name} must be unit vectors", field=name)
        if np.any(np.abs(np.sum(nrm * tan, axis=1)) > _UNIT_TOL):
            raise GeometryError("tangents must be orthogonal to the normals", field="tangents")
        if np.any(area <= 0):
            raise GeometryError("areas [m²] must be positive", field="areas")
        if self.shape is not None:
            rows, cols = (int(s) for s in self.shape)
            if rows < 1 or cols < 1 or rows * cols != n:
                raise ShapeError(
                    f"shape {self.shape} does not match {n} taxels (rows·cols must be n)",
                    field="shape",
                )
            object.__setattr__(self, "shape", (rows, cols))
        if self.pitch is not None:
            object.__setattr__(self, "pitch", positive(self.pitch, "pitch", unit="m"))
        if self.neighbour_distance is not None:
            d = positive(self.neighbour_distance, "neighbour_distance", unit="m")
            object.__setattr__(self, "neighbour_distance", d)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "normals", _readonly(nrm))
        object.__setattr__(self, "tangents", _readonly(tan))
        object.__setattr__(self, "areas", area)

    @property
    def n(self) -> int:
        """Number of taxels."""
        return int(self.positions.shape[0])

    @property
    def bitangents(self) -> FloatArray:
        """(n, 3) second tangent axes, ``normal × tangent``."""
        return np.cross(self.normals, self.tangents)

    @classmethod
    def grid(
        cls,
        rows: int,
        cols: int,
        pitch: float,
        *,
        taxel_area: float | None = None,
        T_link_array: ArrayLike | None = None,
        frame: str = "link",
    ) -> TaxelArray:
        """A flat ``rows × cols`` grid, placed on the link by ``T_link_array``.

        In the array's own frame taxel ``(r, c)`` sits at ``x = (c − (cols−1)/2)·pitch``,
        ``y = (r − (rows−1)/2)·pitch``, ``z = 0``, normal +z, tangent +x; ``T_link_array``
        (4×4, the pose of the array in the link, default identity) moves all of it.

        Args:
            rows: number of rows (along y).
            cols: number of columns (along x).
            pitch: taxel spacing [m].
            taxel_area: area of one taxel [m²]; default ``pitch²``.
            T_link_array: pose of the array frame in the link frame.
            frame: name of the link frame.

        Raises:
            InputError: rows or cols not a positive integer.
            GeometryError: pitch or taxel_area not positive.
        """
        for name, v in (("rows", rows), ("cols", cols)):
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise InputError(f"{name} must be a positive integer, got {v!r}", field=name)
        rows, cols = int(rows), int(cols)
        pitch = positive(pitch, "pitch", unit="m")
        area = pitch**2 if taxel_area is None else positive(taxel_area, "taxel_area", unit="m²")
        r, c = np.divmod(np.arange(rows * cols), cols)
        pos = np.column_stack(
            [(c - (cols - 1) / 2) * pitch, (r - (rows - 1) / 2) * pitch, np.zeros(rows * cols)]
        )
        nrm = np.tile([0.0, 0.0, 1.0], (rows * cols, 1))
        tan = np.tile([1.0, 0.0, 0.0], (rows * cols, 1))
        if T_link_array is not None:
            T = check_transform(T_link_array, "T_link_array")
            R = T[:3, :3]
            pos, nrm, tan = pos @ R.T + T[:3, 3], nrm @ R.T, tan @ R.T
        return cls(pos, nrm, tan, np.full(rows * cols, area), (rows, cols), pitch, frame)

    @classmethod
    def from_points(
        cls,
        positions: ArrayLike,
        normals: ArrayLike,
        areas: ArrayLike,
        *,
        tangents: ArrayLike | None = None,
        frame: str = "link",
        neighbour_distance: float | None = None,
    ) -> TaxelArray:
        """An arbitrary layout (fingertip, curved link patch).

        Args:
            positions: (n, 3) taxel centres [m] in the link frame.
            normals: (n, 3) outward normals (normalised here).
            areas: (n,) taxel areas [m²], or one area for all.
            tangents: (n, 3) first tangent axes, projected on each tangent plane and
                normalised; default the link's +x projected (+y where the normal is near x).
            frame: name of the link frame.
            neighbour_distance: neighbour radius [m] for segmentation; default 1.5 × the
                median nearest-neighbour distance.
        """
        pos = as_float_array(positions, "positions", shape=(None, 3))
        n = pos.shape[0]
        nrm = _unit_rows(as_float_array(normals, "normals", shape=(n, 3)), "normals")
        area = as_float_array(areas, "areas", ndim=(0, 1))
        if area.ndim == 0:
            area = np.full(n, float(area))
        tan = (
            _default_tangents(nrm)
            if tangents is None
            else as_float_array(tangents, "tangents", shape=(n, 3))
        )
        tan = _unit_rows(tan - np.sum(tan * nrm, axis=1, keepdims=True) * nrm, "tangents")
        return cls(pos, nrm, tan, area, None, None, frame, neighbour_distance)


@dataclass(frozen=True, eq=False)
class Contact:
    """One contact region of a frame.

    Attributes:
        force: normal force magnitude Σ p·A [N].
        centroid: (3,) force-weighted mean taxel position [m] in the link frame (sub-taxel).
        centroid_grid: (2,) force-weighted fractional (row, col), or ``None`` off a grid.
        area: Σ A of the contact's taxels [m²].
        taxels: (k,) taxel indices, ascending.
        peak_pressure: largest pressure in the contact [Pa].
        shear: (3,) tangential force Σ A·(s1·t + s2·b) [N] in the link frame, or ``None``.
        id: persistent id set by :class:`ContactTracker`; −1 from a bare processor.
        wrench_in_link: (6,) [N, N·m] the wrench this contact applies to the link (normal and
            shear forces of its taxels), torque about the link frame's origin.
    """

    force: float
    centroid: FloatArray
    centroid_grid: FloatArray | None
    area: float
    taxels: IntArray
    peak_pressure: float
    shear: FloatArray | None
    id: int = -1
    wrench_in_link: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class FrameResult:
    """Everything one frame of pressures says.

    Attributes:
        t: time stamp [s], or ``None``.
        total_force: Σ p·A over all contacts [N].
        cop: (3,) centre of pressure [m] in the link frame (NaN without contact).
        cop_grid: (2,) fractional (row, col) of the centre of pressure, or ``None`` off a grid
            (NaN without contact).
        contact_area: Σ A over all contacts [m²].
        contacts: the contacts, in order of their lowest taxel index.
        wrench_in_link: (6,) [N, N·m] wrench the environment applies to the link, torque about
            the link frame's origin.
        saturated: (n,) True where the pressure reached the processor's saturation.
        pressure: (n,) the pressures used [Pa] (a read-only copy).
        frame: name of the link frame.
    """

    t: float | None
    total_force: float
    cop: FloatArray
    cop_grid: FloatArray | None
    contact_area: float
    contacts: tuple[Contact, ...]
    wrench_in_link: FloatArray
    saturated: NDArray[np.bool_]
    pressure: FloatArray
    frame: str = "link"

    @property
    def n_contacts(self) -> int:
        """Number of contacts."""
        return len(self.contacts)


def _neighbour_edges(positions: FloatArray, distance: float | None) -> tuple[IntArray, float]:
    """(2, m) edges ``i < j`` of the neighbour graph, and the spacing [m]."""
    n = positions.shape[0]
    if n < 2:
        return np.empty((2, 0), np.intp), float(distance or 1.0)
    tree = cKDTree(positions)
    nn = tree.query(positions, k=2)[0][:, 1]
    spacing = float(np.median(nn))
    if spacing <= 0:
        raise GeometryError("taxel positions coincide", field="positions")
    radius = 1.5 * spacing if distance is None else distance
    pairs = tree.query_pairs(radius, output_type="ndarray").astype(np.intp)
    return np.ascontiguousarray(pairs.reshape(-1, 2).T), spacing


def _components(n: int, ea: IntArray, eb: IntArray) -> IntArray:
    """Component of each of ``n`` nodes joined by edges ``(ea, eb)``: its smallest node index.

    Union-find in whole-array steps: hook the larger of the two roots of every edge onto the
    smaller, then jump pointers until every node points at its root; repeat until no edge
    joins two roots. A handful of rounds for contact-sized blobs.
    """
    roots = np.arange(n)
    while True:
        ru, rv = roots[ea], roots[eb]
        differ = ru != rv
        if not differ.any():
            return roots
        ru, rv = ru[differ], rv[differ]
        np.minimum.at(roots, np.maximum(ru, rv), np.minimum(ru, rv))
        while True:
            jumped = roots[roots]
            if np.array_equal(jumped, roots):
                break
            roots = jumped


class ArrayProcessor:
    """Per-frame processing of one taxel array (state: only the precomputed geometry).

    Args:
        array: the geometry.
        threshold: taxels with pressure above this [Pa] are in contact.
        saturation: readings at or above this [Pa] are flagged saturated (not an error).
        connectivity: 4 or 8 neighbours on a grid (ignored off a grid, where the neighbour
            graph of :attr:`TaxelArray.neighbour_distance` decides).
        min_taxels: components with fewer taxels are dropped as noise.
    """

    def __init__(
        self,
        array: TaxelArray,
        *,
        threshold: float = 500.0,
        saturation: float | None = None,
        connectivity: int = 8,
        min_taxels: int = 1,
    ) -> None:
        if not isinstance(array, TaxelArray):
            raise InputError("array must be a TaxelArray", field="array")
        if connectivity not in (4, 8):
            raise InputError(
                f"connectivity must be 4 or 8, got {connectivity!r}", field="connectivity"
            )
        if isinstance(min_taxels, bool) or int(min_taxels) != min_taxels or min_taxels < 1:
            raise InputError(
                f"min_taxels must be an integer ≥ 1, got {min_taxels!r}", field="min_taxels"
            )
        self.array = array
        self.threshold = positive(threshold, "threshold", allow_zero=True, unit="Pa")
        self.saturation = None if saturation is None else positive(saturation, "saturation")
        self.connectivity = int(connectivity)
        self.min_taxels = int(min_taxels)
        n, pos, A = array.n, array.positions, array.areas
        nrm, t1 = array.normals, array.tangents
        t2 = np.cross(nrm, t1)
        self._n = n
        # One gather and one reduceat per frame: column 0 is summed as is (area), the others
        # after multiplying by p: [force, force·position, force·(row, col), wrench]. The
        # wrench of taxel i is p·G_i + s1·H1_i + s2·H2_i, f_i = −p·A·n + A·(s1·t1 + s2·t2),
        # τ_i = r_i × f_i.
        cols: list[FloatArray] = [A, A, A[:, None] * pos]
        if array.shape is not None:
            r, c = np.divmod(np.arange(n), array.shape[1])
            cols.append(A[:, None] * np.column_stack([r, c]).astype(float))
        cols += [-A[:, None] * nrm, -A[:, None] * np.cross(pos, nrm)]
        self._tab = np.ascontiguousarray(np.column_stack(cols))
        self._H1 = np.column_stack([A[:, None] * t1, A[:, None] * np.cross(pos, t1)])
        self._H2 = np.column_stack([A[:, None] * t2, A[:, None] * np.cross(pos, t2)])
        self._no_saturation = _readonly(np.zeros(n, bool))
        if array.shape is not None:
            self._structure = ndimage.generate_binary_structure(2, 1 if connectivity == 4 else 2)
            self.spacing = float(array.pitch) if array.pitch else float(np.sqrt(np.median(A)))
        else:
            self._edges, self.spacing = _neighbour_edges(pos, array.neighbour_distance)
        self._n_mean = 5 if array.shape is None else 7
        self._zero_wrench = _readonly(np.zeros(6))
        self._empty = _readonly(np.full(3, np.nan))
        self._empty_grid = None if array.shape is None else _readonly(np.full(2, np.nan))

    def _as_frame(self, value: ArrayLike, name: str, trailing: tuple[int, ...]) -> FloatArray:
        a = as_float_array(value, name, finite=False)
        shape = self.array.shape
        if a.shape == (self._n, *trailing):
            pass
        elif shape is not None and a.shape == (*shape, *trailing):
            a = a.reshape(self._n, *trailing)
        else:
            want = f"({self._n}{''.join(f', {k}' for k in trailing)})"
            if shape is not None:
                want += f" or ({shape[0]}, {shape[1]}{''.join(f', {k}' for k in trailing)})"
            raise ShapeError(f"{name} must have shape {want}, got {a.shape}", field=name)
        if not math.isfinite(a.sum()):  # one reduction; locate the culprits only on failure
            bad = np.flatnonzero(~np.isfinite(a.reshape(self._n, -1)).all(axis=1))
            if bad.size:
                first = bad[:10]
                where = ", ".join(str(int(i)) for i in first) + (", ..." if bad.size > 10 else "")
                if shape is not None:
                    rows, cols = np.divmod(first, shape[1])
                    pairs = zip(rows, cols, strict=True)
                    where += " (row, col: " + ", ".join(f"({r}, {c})" for r, c in pairs) + ")"
                raise NonFiniteError(
                    f"{name} is NaN/Inf at {bad.size} taxel(s): {where}; mark dead taxels "
                    "(e.g. set them to 0) before processing",
                    field=name,
                )
        return _readonly(a)

    def _label(self, active: NDArray[np.bool_]) -> tuple[IntArray, IntArray, int]:
        """Active taxel indices, their component labels (1..k), k."""
        shape = self.array.shape
        if shape is not None:
            lab2d, k = ndimage.label(active.reshape(shape), self._structure)
            flat = lab2d.ravel()
            idx = flat.nonzero()[0]
            return idx, flat[idx], int(k)
        idx = active.nonzero()[0]
        ei, ej = self._edges
        keep = active[ei] & active[ej]
        comp = _components(self._n, ei[keep], ej[keep])
        uniq, lab = np.unique(comp[idx], return_inverse=True)
        return idx, lab.ravel() + 1, len(uniq)

    def process(
        self, pressure: ArrayLike, *, shear: ArrayLike | None = None, t: float | None = None
    ) -> FrameResult:
        """Process one frame.

        Args:
            pressure: (n,) or (rows, cols) taxel pressures [Pa].
            shear: (n, 2) or (rows, cols, 2) shear stresses [Pa] along (tangent,
                normal × tangent), for three-axis taxels.
            t: time stamp [s], carried into the result.

        Raises:
            ShapeError: pressure or shear of the wrong shape.
            NonFiniteError: NaN/Inf taxels (the message lists them).
            RecordingError: ``t`` not finite.
        """
        if t is not None:
            t = float(t)
            if not math.isfinite(t):
                raise RecordingError(f"t must be a finite time [s], got {t}", field="t")
        p = self._as_frame(pressure, "pressure", ())
        s = None if shear is None else self._as_frame(shear, "shear", (2,))
        saturated = self._no_saturation if self.saturation is None else p >= self.saturation
        idx, lab, k = self._label(p > self.threshold)
        if k > 1:
            order = lab.argsort(kind="stable")
            idx, lab = idx[order], lab[order]
            counts = np.bincount(lab, minlength=k + 1)[1:]
        elif k:
            counts = np.array([idx.size])
        if k and self.min_taxels > 1:
            keep = counts[lab - 1] >= self.min_taxels
            idx, counts = idx[keep], counts[counts >= self.min_taxels]
            k = len(counts)
        if not k:
            return FrameResult(t, 0.0, self._empty, self._empty_grid, 0.0, (), self._zero_wrench,
                               _readonly(saturated), p, self.array.frame)  # fmt: skip
        ends = counts.cumsum()
        starts = ends - counts
        _readonly(idx)
        ps = p[idx]
        w = self._tab[idx]
        w[:, 1:] *= ps[:, None]
        sums = np.add.reduceat(w, starts, axis=0) if k > 1 else w.sum(axis=0, keepdims=True)
        peak = np.maximum.reduceat(ps, starts).tolist()
        shear_k = None
        if s is not None:
            ss = s[idx]
            ws = ss[:, :1] * self._H1[idx] + ss[:, 1:] * self._H2[idx]
            sums[:, -6:] += np.add.reduceat(ws, starts, axis=0)
            shear_k = _readonly(np.add.reduceat(ws[:, :3], starts, axis=0))
        _readonly(sums)
        wrench_k = sums[:, -6:]
        # centroid and (row, col) in one division: columns 2..5 or 2..7 of sums.
        mean = _readonly(sums[:, 2 : self._n_mean] / sums[:, 1:2])
        area, force = sums[:, 0].tolist(), sums[:, 1].tolist()
        on_grid = self.array.shape is not None
        contacts = tuple(
            Contact(
                force[j], mean[j, :3], mean[j, 3:] if on_grid else None, area[j],
                idx[starts[j] : ends[j]], peak[j], None if shear_k is None else shear_k[j],
                -1, wrench_k[j],
            )
            for j in range(k)
        )  # fmt: skip
        tot = sums.sum(axis=0) if k > 1 else sums[0]
        cop = _readonly(tot[2 : self._n_mean] / tot[1])
        wrench = _readonly(tot[-6:].copy()) if k > 1 else wrench_k[0]
        return FrameResult(t, float(tot[1]), cop[:3], cop[3:] if on_grid else None,
                           float(tot[0]), contacts, wrench, _readonly(saturated), p,
                           self.array.frame)  # fmt: skip


def process_frame(array: TaxelArray, pressure: ArrayLike, **kw: Any) -> FrameResult:
    """One frame through a fresh :class:`ArrayProcessor`; build the processor once for streams.

    ``kw`` holds ``shear`` and ``t`` (for :meth:`ArrayProcessor.process`) and the processor's
    keyword arguments (``threshold``, ``saturation``, ``connectivity``, ``min_taxels``).
    """
    call = {key: kw.pop(key) for key in ("shear", "t") if key in kw}
    return ArrayProcessor(array, **kw).process(pressure, **call)


@dataclass(frozen=True)
class ContactEvent:
    """A contact appeared (``"onset"``) or disappeared (``"release"``).

    Attributes:
        kind: ``"onset"`` or ``"release"``.
        id: the contact's persistent id.
        t: time of the frame that showed the event [s].
        centroid: (3,) the contact's centroid [m] (first seen, or last seen for a release).
        force: its normal force [N] (first or last seen).
    """

    kind: str
    id: int
    t: float
    centroid: FloatArray
    force: float


@dataclass
class _Track:
    centroid: FloatArray
    force: float
    missed: int = 0


class ContactTracker:
    """Persistent contact ids over a stream of frames (nearest-centroid assignment).

    Each frame's contacts are matched to the live tracks by a minimum-total-distance
    assignment (``scipy.optimize.linear_sum_assignment``), pairs farther apart than
    ``max_jump`` not allowed. An unmatched contact starts a new id (an ``"onset"``); a track
    unmatched for ``release_frames`` frames in a row ends (a ``"release"``).

    Args:
        processor: processes each frame.
        max_jump: largest centroid move [m] between frames of one contact; default 3 × the
            array's spacing.
        release_frames: frames without a match before a contact counts as released.
    """

    def __init__(
        self, processor: ArrayProcessor, *, max_jump: float | None = None, release_frames: int = 1
    ) -> None:
        if not isinstance(processor, ArrayProcessor):
            raise InputError("processor must be an ArrayProcessor", field="processor")
        if isinstance(release_frames, bool) or int(release_frames) != release_frames:
            raise InputError("release_frames must be an integer", field="release_frames")
        if release_frames < 1:
            raise InputError("release_frames must be ≥ 1", field="release_frames")
        self.processor = processor
        self.max_jump = (
            3.0 * processor.spacing if max_jump is None else positive(max_jump, "max_jump")
        )
        self.release_frames = int(release_frames)
        self._tracks: dict[int, _Track] = {}
        self._t_last: float | None = None
        self._next_id = 0

    def reset(self) -> None:
        """Forget all tracks and the last time stamp (ids keep counting up, never reused)."""
        self._tracks, self._t_last = {}, None

    @property
    def active_ids(self) -> tuple[int, ...]:
        """Ids of the tracks alive now (including those missed for fewer frames than needed)."""
        return tuple(self._tracks)

    def update(
        self, t: float, pressure: ArrayLike, *, shear: ArrayLike | None = None
    ) -> tuple[FrameResult, list[ContactEvent]]:
        """Process a frame at time ``t`` [s]; its result with contact ids, and the events.

        Raises:
            RecordingError: ``t`` not finite or not after the previous frame's (the tracker's
                state is then unchanged).
            ShapeError, NonFiniteError: as :meth:`ArrayProcessor.process`.
        """
        t = float(t)
        if not math.isfinite(t):
            raise RecordingError(f"t must be a finite time [s], got {t}", field="t")
        if self._t_last is not None and t <= self._t_last:
            what = "repeats" if t == self._t_last else "comes before"
            raise RecordingError(
                f"frame at t = {t!r} {what} the previous frame (t = {self._t_last!r}); "
                "frames must come in strictly increasing time",
                field="t",
            )
        frame = self.processor.process(pressure, shear=shear, t=t)
        ids = list(self._tracks)
        contacts = frame.contacts
        matched: dict[int, int] = {}  # contact index -> track id
        if ids and contacts:
            C = np.array([self._tracks[i].centroid for i in ids])
            X = np.array([c.centroid for c in contacts])
            D = np.linalg.norm(C[:, None, :] - X[None, :, :], axis=2)
            gate = D <= self.max_jump
            rows, cols = linear_sum_assignment(np.where(gate, D, 1e6 * (1.0 + D.max())))
            matched = {int(c): ids[r] for r, c in zip(rows, cols, strict=True) if gate[r, c]}
        tracks = {i: _Track(tr.centroid, tr.force, tr.missed + 1) for i, tr in self._tracks.items()}
        next_id = self._next_id
        events: list[ContactEvent] = []
        out: list[Contact] = []
        for j, c in enumerate(contacts):
            if j in matched:
                cid = matched[j]
            else:
                cid, next_id = next_id, next_id + 1
                events.append(ContactEvent("onset", cid, t, c.centroid, c.force))
            tracks[cid] = _Track(c.centroid, c.force, 0)
            out.append(replace(c, id=cid))
        for i in ids:
            tr = tracks[i]
            if tr.missed >= self.release_frames:
                events.append(ContactEvent("release", i, t, tr.centroid, tr.force))
                del tracks[i]
        self._tracks, self._next_id, self._t_last = tracks, next_id, t
        return replace(frame, contacts=tuple(out)), events

    def run(
        self, t: ArrayLike, pressures: ArrayLike, *, shears: ArrayLike | None = None
    ) -> tuple[list[FrameResult], list[ContactEvent]]:
        """The batch path: :meth:`update` over ``(N,)`` times and ``(N, ...)`` frames."""
        times = as_float_array(t, "t", ndim=1)
        frames = np.asarray(pressures)
        shear_frames = None if shears is None else np.asarray(shears)
        if frames.shape[0] != times.shape[0]:
            raise ShapeError(f"{times.size} times but {frames.shape[0]} frames", field="pressures")
        results: list[FrameResult] = []
        events: list[ContactEvent] = []
        for i, ti in enumerate(times):
            r, ev = self.update(
                ti, frames[i], shear=None if shear_frames is None else shear_frames[i]
            )
            results.append(r)
            events.extend(ev)
        return results, events
