"""The abstract elastic structure of a force/torque sensor, and its design report.

An elastic structure maps the wrench the environment applies to the sensor's load side (in the
sensor frame, torque about the sensor origin) linearly to the strains its gauges read::

    u = C · W                      (1)

with ``C`` the n×a compliance matrix [strain per N, strain per N·m] (a = 6 for a six-axis sensor,
m = 3 for a force-only one). Its pseudo-inverse ``K = pinv(C)`` is the ideal calibration matrix,
``W = K · u`` (2), the seed a calibration refines.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive, readonly
from forcesense.errors import LinearRangeError, ShapeError

__all__ = ["ElasticStructure", "StructureReport"]

SIX_AXES: tuple[str, ...] = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
FORCE_AXES: tuple[str, ...] = ("Fx", "Fy", "Fz")


@dataclass(frozen=True)
class StructureReport:
    """Design figures of merit of an elastic structure.

    Attributes:
        axis_names: names of the load axes, e.g. ``("Fx", ..., "Mz")``.
        condition_number: 2-norm condition number of the compliance ``C`` (the ratio of its
            largest to smallest singular value). The singular values of ``K = pinv(C)`` are the
            reciprocals of those of ``C``, so ``cond(K) == cond(C)``. It mixes units (strain/N
            and strain/(N·m)), so it depends on the choice of [N] and [N·m].
        sensitivity: (m,) norm of each column of ``C`` [strain/N or strain/(N·m)].
        noise_gain: (m,) norm of each row of ``K``: with i.i.d. gauge noise of std σ, the wrench
            noise std on that axis is ``noise_gain · σ`` [N or N·m per unit strain].
        cross_coupling: (a, a) ``|cos|`` of the angle between columns of ``C`` (1 on the
            diagonal): how alike two axes look to the gauges (0 = orthogonal patterns).
        rated_load: (m,) per axis, the load along that axis alone that brings the most strained
            gauge to ``strain_limit`` [N or N·m].
    """

    axis_names: tuple[str, ...]
    condition_number: float
    sensitivity: FloatArray
    noise_gain: FloatArray
    cross_coupling: FloatArray
    rated_load: FloatArray

    def to_dict(self) -> dict[str, Any]:
        """Return the report as plain Python types (JSON-serializable)."""
        return {
            "axis_names": list(self.axis_names),
            "condition_number": float(self.condition_number),
            "sensitivity": [float(v) for v in self.sensitivity],
            "noise_gain": [float(v) for v in self.noise_gain],
            "cross_coupling": [[float(v) for v in row] for row in self.cross_coupling],
            "rated_load": [float(v) for v in self.rated_load],
        }


class ElasticStructure(ABC):
    """A linear elastic sensor body with strain gauges, ``u = C · W``.

    Subclasses set ``axis_names``, ``gauge_names`` and ``strain_limit`` (through
    :meth:`_init_base`) and implement :meth:`_compute_compliance`.

    Attributes:
        axis_names: load axes, ``("Fx","Fy","Fz","Mx","My","Mz")`` or ``("Fx","Fy","Fz")``.
        gauge_names: one name per gauge, in the row order of ``compliance``.
        strain_limit: [-] the allowed peak gauge strain (e.g. yield strain over a safety factor):
            the edge of the linear region. It is checked at the gauges only; the peak strain
            elsewhere in the body (a beam root, a joint) may be higher, so derate it for that.
    """

    axis_names: tuple[str, ...]
    gauge_names: tuple[str, ...]
    strain_limit: float

    def _init_base(
        self, axis_names: tuple[str, ...], gauge_names: tuple[str, ...], strain_limit: float
    ) -> None:
        self.axis_names = tuple(axis_names)
        self.gauge_names = tuple(gauge_names)
        self.strain_limit = positive(strain_limit, "strain_limit", unit="-")
        self._compliance: FloatArray | None = None

    @abstractmethod
    def _compute_compliance(self) -> FloatArray:
        """Return the (n_gauges, n_axes) compliance matrix; called once."""

    @property
    def n_gauges(self) -> int:
        """Number of strain gauges n."""
        return len(self.gauge_names)

    @property
    def n_axes(self) -> int:
        """Number of load axes m (6 or 3)."""
        return len(self.axis_names)

    @property
    def compliance(self) -> FloatArray:
        """The (n, a) compliance ``C`` of equation (1) [strain/N, strain/(N·m)], read-only."""
        if self._compliance is None:
            C = self._compute_compliance()
            if C.shape != (self.n_gauges, self.n_axes):  # pragma: no cover - subclass bug
                raise RuntimeError(
                    f"{type(self).__name__}._compute_compliance returned shape {C.shape}, "
                    f"expected ({self.n_gauges}, {self.n_axes})"
                )
            self._compliance = readonly(np.array(C, dtype=np.float64))
        return self._compliance

    def _check_wrench(self, wrench: ArrayLike, name: str = "wrench") -> FloatArray:
        w = as_float_array(wrench, name, ndim=(1, 2))
        if w.shape[-1] != self.n_axes:
            raise ShapeError(
                f"{name} must have shape ({self.n_axes},) or (N, {self.n_axes}) as "
                f"[{' '.join(self.axis_names)}], got {w.shape}",
                field=name,
            )
        return w

    def _utilization(self, strains: FloatArray) -> FloatArray:
        return np.max(np.abs(strains), axis=-1) / self.strain_limit

    def strains(self, wrench: ArrayLike, *, check_range: bool = True) -> FloatArray:
        """Gauge strains for applied wrenches, equation (1).

        Args:
            wrench: (a,) or (N, a) loads [N, N·m], in the sensor frame about its origin.
            check_range: raise when a load leaves the linear region.

        Returns:
            (n,) or (N, n) strains [-], in the order of ``gauge_names``.

        Raises:
            ShapeError: ``wrench`` is not (a,) or (N, a).
            NonFiniteError: ``wrench`` holds NaN or Inf.
            LinearRangeError: ``check_range`` is true and a sample's peak ``|strain|`` exceeds
                ``strain_limit``.
        """
        w = self._check_wrench(wrench)
        u = w @ self.compliance.T
        if check_range:
            util = np.atleast_1d(self._utilization(u))
            over = np.flatnonzero(util > 1.0)
            if over.size:
                i = int(over[0])
                g = int(np.argmax(np.abs(np.atleast_2d(u)[i])))
                raise LinearRangeError(
                    f"wrench sample {i} strains gauge {self.gauge_names[g]!r} to "
                    f"utilization {util[i]:.4g} (> 1, strain_limit {self.strain_limit:g}); "
                    f"{over.size} sample(s) exceed the linear region, worst {util.max():.4g}. "
                    "Keep each axis within rated_load() or pass check_range=False",
                    utilization=float(util.max()),
                )
        return u

    def utilization(self, wrench: ArrayLike) -> FloatArray | float:
        """Peak gauge ``|strain| / strain_limit`` per sample (>1 is outside the linear region).

        Args:
            wrench: (a,) or (N, a) loads [N, N·m].

        Returns:
            a float for a single wrench, else an (N,) array [-].
        """
        util = self._utilization(self.strains(wrench, check_range=False))
        return float(util) if np.ndim(util) == 0 else util

    def ideal_calibration(self) -> FloatArray:
        """The ideal calibration ``K = pinv(C)``, (a, n), so that ``W = K · u`` (2)."""
        return np.asarray(np.linalg.pinv(self.compliance), dtype=np.float64)

    def rated_load(self) -> FloatArray:
        """Per axis, the single-axis load that takes the most strained gauge to the limit.

        ``rated_j = strain_limit / max_i |C_ij|`` (3).

        Returns:
            (m,) rated loads [N for forces, N·m for torques].
        """
        return self.strain_limit / np.max(np.abs(self.compliance), axis=0)

    def report(self) -> StructureReport:
        """Figures of merit of the design; see :class:`StructureReport`."""
        C = self.compliance
        K = self.ideal_calibration()
        sens = np.linalg.norm(C, axis=0)
        coupling = np.abs(C.T @ C) / np.outer(sens, sens)
        np.fill_diagonal(coupling, 1.0)
        return StructureReport(
            axis_names=self.axis_names,
            condition_number=float(np.linalg.cond(C)),
            sensitivity=readonly(sens),
            noise_gain=readonly(np.linalg.norm(K, axis=1)),
            cross_coupling=readonly(coupling),
            rated_load=readonly(self.rated_load()),
        )
