"""Geometry of a taxel array: where the taxels sit on the link, their normals, tangents, areas.

A :class:`TaxelArray` is a regular grid (:meth:`TaxelArray.grid`) or an arbitrary layout on a
curved surface (:meth:`TaxelArray.from_points`), in the frame of the link it is mounted on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive, readonly
from forcesense.errors import GeometryError, InputError, ShapeError
from forcesense.spatial import check_transform

__all__ = ["TaxelArray"]

_UNIT_TOL = 1e-6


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
        object.__setattr__(self, "normals", readonly(nrm))
        object.__setattr__(self, "tangents", readonly(tan))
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
