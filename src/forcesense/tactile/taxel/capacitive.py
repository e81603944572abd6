r"""A capacitive taxel and its RC-timing read-out.

:class:`CapacitiveTaxel` (the transducer), :class:`RcTimer` (the read-out) and
:class:`CapacitiveChain` (both, pressure → counts and back).

Two rectangular electrodes of width a and length b [m] on either side of a compressible
dielectric layer of rest thickness d0 [m], relative permittivity εr [-], Young's modulus E
[Pa]. A normal pressure p [Pa] compresses the layer by the strain ε [-] of the
strain-stiffening (limiting-strain) law::

    p = E·ε / (1 − ε/ε_lim)        ⇔        ε = p·ε_lim / (E·ε_lim + p)

small-strain modulus E, tangent modulus E/(1 − ε/ε_lim)² growing without bound as ε → ε_lim
(0 < ε_lim < 1), so the gap d = d0·(1 − ε) never falls below d0·(1 − ε_lim) > 0. The
capacitance is the parallel-plate C = ε0·εr·a·b/d, or with ``fringe=True`` Palmer's
fringe-field correction for rectangular plates (H. B. Palmer, "The capacitance of a
parallel-plate capacitor by the Schwartz-Christoffel transformation", Trans. AIEE 56 (1937)
363-366)::

    C = ε0·εr·(a·b/d)·[1 + d/(π·a)·(1 + ln(2π·a/d))]·[1 + d/(π·b)·(1 + ln(2π·b/d))]

(valid for d ≲ min(a, b), which is enforced; the field outside the plates is taken to be in
the same dielectric). An RC timer charges C through R to a threshold V_th = ρ·V_supply and
counts clock ticks: t = R·C·ln(1/(1 − ρ)), counts = ⌊t·f⌋.

Noise is drawn only from the :class:`numpy.random.Generator` the caller passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, gaussian_noise, positive
from forcesense.errors import GeometryError, InputError
from forcesense.tactile.checks import fraction, non_negative
from forcesense.tactile.taxel.reading import TaxelReading, check_bits, check_codes

__all__ = ["EPSILON_0", "CapacitiveChain", "CapacitiveTaxel", "RcTimer"]

EPSILON_0 = 8.8541878188e-12
"""Vacuum permittivity ε0 [F/m] (CODATA 2022)."""

_BISECTION_STEPS = 80  # halves ε_lim < 1 down to below one ulp of any ε in [0, 1)


@dataclass(frozen=True)
class CapacitiveTaxel:
    """A parallel-plate capacitive taxel over a strain-stiffening dielectric (module docstring).

    Attributes:
        width: electrode side a [m].
        length: electrode side b [m].
        thickness: rest thickness d0 of the dielectric layer [m].
        youngs_modulus: small-strain Young's modulus E of the layer [Pa].
        relative_permittivity: εr of the layer [-].
        strain_limit: ε_lim, the compressive strain approached as p → ∞, in (0, 1) [-].
        fringe: apply Palmer's fringe-field correction.
    """

    width: float
    length: float
    thickness: float
    youngs_modulus: float
    relative_permittivity: float = 3.0
    strain_limit: float = 0.5
    fringe: bool = False

    def __post_init__(self) -> None:
        for name, unit in (
            ("width", "m"),
            ("length", "m"),
            ("thickness", "m"),
            ("youngs_modulus", "Pa"),
            ("relative_permittivity", "-"),
        ):
            object.__setattr__(self, name, positive(getattr(self, name), name, unit=unit))
        if self.relative_permittivity < 1.0:
            raise GeometryError(
                f"relative_permittivity [-] must be at least 1, got {self.relative_permittivity}",
                field="relative_permittivity",
            )
        lim = fraction(self.strain_limit, "strain_limit", allow_zero=False)
        object.__setattr__(self, "strain_limit", lim)
        if self.fringe and self.thickness > min(self.width, self.length):
            raise GeometryError(
                f"Palmer's fringe correction needs thickness ≤ min(width, length), got "
                f"d0 = {self.thickness:.3g} m for a {self.width:.3g} × {self.length:.3g} m plate",
                field="thickness",
            )

    @property
    def area(self) -> float:
        """Electrode area a·b [m²]."""
        return self.width * self.length

    @property
    def rest_capacitance(self) -> float:
        """Capacitance at zero pressure [F]."""
        return float(self._capacitance_at_strain(np.zeros(())))

    @property
    def limit_capacitance(self) -> float:
        """Capacitance approached as p → ∞ (ε → ε_lim) [F]; no pressure reaches it."""
        return float(self._capacitance_at_strain(np.full((), self.strain_limit)))

    def strain(self, pressure: ArrayLike) -> FloatArray:
        """Return the compressive strain ε = p·ε_lim/(E·ε_lim + p) [-] of the layer.

        Args:
            pressure: normal pressure p ≥ 0 [Pa], any shape.
        """
        p = non_negative(pressure, "pressure", "Pa")
        lim = self.strain_limit
        return p * lim / (self.youngs_modulus * lim + p)

    def pressure_from_strain(self, strain: ArrayLike) -> FloatArray:
        """Return p = E·ε/(1 − ε/ε_lim) [Pa], the inverse of :meth:`strain`.

        Args:
            strain: compressive strain in [0, ε_lim) [-], any shape.
        """
        eps = non_negative(strain, "strain", "-")
        if eps.size and np.max(eps) >= self.strain_limit:
            raise InputError(
                f"strain [-] must stay below strain_limit {self.strain_limit}, "
                f"got {np.max(eps):.6g}",
                field="strain",
            )
        return self.youngs_modulus * eps / (1.0 - eps / self.strain_limit)

    def gap(self, pressure: ArrayLike) -> FloatArray:
        """Return the electrode gap d = d0·(1 − ε(p)) [m].

        Args:
            pressure: normal pressure p ≥ 0 [Pa], any shape.
        """
        return self.thickness * (1.0 - self.strain(pressure))

    def _capacitance_at_strain(self, eps: FloatArray) -> FloatArray:
        d = self.thickness * (1.0 - eps)
        c = EPSILON_0 * self.relative_permittivity * self.area / d
        if self.fringe:
            for side in (self.width, self.length):
                c = c * (1.0 + d / (np.pi * side) * (1.0 + np.log(2.0 * np.pi * side / d)))
        return np.asarray(c, dtype=np.float64)

    def capacitance(self, pressure: ArrayLike) -> FloatArray:
        """Return the taxel's capacitance C(p) [F] (with Palmer's correction if ``fringe``).

        Args:
            pressure: normal pressure p ≥ 0 [Pa], any shape.

        Raises:
            NonFiniteError: NaN/Inf in pressure.
            InputError: a negative pressure.
        """
        return self._capacitance_at_strain(self.strain(pressure))

    def pressure_from_capacitance(
        self, capacitance: ArrayLike, *, clip: bool = False
    ) -> FloatArray:
        """Return the pressure p [Pa] whose capacitance is ``capacitance`` [F]: exact inverse.

        Closed form without fringe (ε = 1 − C_rest/C); with fringe a vectorized bisection on
        ε ∈ [0, ε_lim), where C is strictly increasing, run to below one ulp.

        Args:
            capacitance: C [F], any shape.
            clip: map C below the rest capacitance (noise, quantization) to 0 Pa instead of
                raising.

        Raises:
            InputError: C below the rest capacitance (unless ``clip``), or at or above
                :attr:`limit_capacitance`, which no finite pressure gives.
        """
        c = as_float_array(capacitance, "capacitance")
        c_rest, c_lim = self.rest_capacitance, self.limit_capacitance
        if c.size and np.max(c) >= c_lim:
            raise InputError(
                f"capacitance {np.max(c):.6g} F reaches the limit {c_lim:.6g} F of the fully "
                "stiffened layer, which no finite pressure gives; check the read-out's stray "
                "capacitance",
                field="capacitance",
            )
        if not clip and c.size and np.min(c) < c_rest:
            raise InputError(
                f"capacitance {np.min(c):.6g} F is below the rest capacitance {c_rest:.6g} F; "
                "pass clip=True to read it as 0 Pa",
                field="capacitance",
            )
        c = np.maximum(c, c_rest)
        if not self.fringe:
            eps = np.clip(1.0 - c_rest / c, 0.0, None)
        else:
            lo = np.zeros_like(c)
            hi = np.full_like(c, self.strain_limit)
            for _ in range(_BISECTION_STEPS):
                mid = 0.5 * (lo + hi)
                above = self._capacitance_at_strain(mid) > c
                hi = np.where(above, mid, hi)
                lo = np.where(above, lo, mid)
            eps = np.where(c <= c_rest, 0.0, 0.5 * (lo + hi))
        return self.pressure_from_strain(eps)


@dataclass(frozen=True)
class RcTimer:
    """RC-timing capacitance read-out: charge C through R to ρ·V_supply, count clock ticks.

    t = R·(C + C_stray)·k with k = ln(1/(1 − ρ)); counts = ⌊t·f + jitter⌋, clipped to
    0..2^bits − 1. Code N reconstructs to the centre of its bin, t = (N + ½)/f, so the
    capacitance step is ΔC = 1/(f·R·k) [F] and the quantization error has std ΔC/√12.
    Defaults resolve 14.4 fF and span 1 pF to 1 nF (69 to 69 000 counts).

    Attributes:
        resistance: charging resistor R [Ω].
        clock_hz: counter clock f [Hz].
        threshold_ratio: ρ = V_th/V_supply in (0, 1) [-].
        stray_capacitance: C_stray of pin and trace, in parallel with the taxel [F].
        jitter_rms: white timing noise of the threshold crossing, std per reading [s].
        counter_bits: counter width [bit], 2..48.
    """

    resistance: float = 1e6
    clock_hz: float = 100e6
    threshold_ratio: float = 0.5
    stray_capacitance: float = 0.0
    jitter_rms: float = 0.0
    counter_bits: int = 24

    def __post_init__(self) -> None:
        object.__setattr__(self, "resistance", positive(self.resistance, "resistance", unit="Ω"))
        object.__setattr__(self, "clock_hz", positive(self.clock_hz, "clock_hz", unit="Hz"))
        rho = fraction(self.threshold_ratio, "threshold_ratio", allow_zero=False)
        object.__setattr__(self, "threshold_ratio", rho)
        for name, unit in (("stray_capacitance", "F"), ("jitter_rms", "s")):
            object.__setattr__(
                self, name, positive(getattr(self, name), name, allow_zero=True, unit=unit)
            )
        object.__setattr__(
            self, "counter_bits", check_bits(self.counter_bits, "counter_bits", 2, 48)
        )

    @property
    def log_factor(self) -> float:
        """The charge time in units of R·C, k = ln(1/(1 − ρ)) [-]."""
        return -math.log1p(-self.threshold_ratio)

    @property
    def capacitance_step(self) -> float:
        """Capacitance of one count, ΔC = 1/(f·R·k) [F]."""
        return 1.0 / (self.clock_hz * self.resistance * self.log_factor)

    @property
    def count_noise_rms(self) -> float:
        """Timing noise in counts, jitter_rms·f [counts] (before quantization)."""
        return self.jitter_rms * self.clock_hz

    @property
    def max_count(self) -> int:
        """Largest counter value, 2^bits − 1 [counts]."""
        return (1 << self.counter_bits) - 1

    def charge_time(self, capacitance: ArrayLike) -> FloatArray:
        """Return t = R·(C + C_stray)·k [s].

        Args:
            capacitance: taxel capacitance C ≥ 0 [F], any shape.
        """
        c = non_negative(capacitance, "capacitance", "F")
        return self.resistance * (c + self.stray_capacitance) * self.log_factor

    def to_counts(
        self, capacitance: ArrayLike, rng: np.random.Generator | None = None
    ) -> TaxelReading:
        """Return the counter value of each capacitance [F], with jitter drawn from ``rng``.

        Raises:
            InputError: jitter is configured but ``rng`` is not a numpy Generator.
        """
        ticks = self.charge_time(capacitance) * self.clock_hz
        ticks = ticks + gaussian_noise(rng, self.count_noise_rms, ticks.shape, "jitter_rms")
        raw = np.floor(ticks)
        saturated = (raw < 0) | (raw > self.max_count)
        return TaxelReading(np.clip(raw, 0, self.max_count).astype(np.int64), saturated)

    def capacitance_from_counts(self, counts: ArrayLike) -> FloatArray:
        """Return C = (N + ½)/(f·R·k) − C_stray [F], the centre of each count's bin.

        Args:
            counts: counter values in 0..2^bits − 1, any shape.
        """
        n = check_codes(counts, self.max_count + 1)
        return (n + 0.5) * self.capacitance_step - self.stray_capacitance


@dataclass(frozen=True)
class CapacitiveChain:
    """A capacitive taxel read by an RC timer: pressure [Pa] → C [F] → counts, and back.

    Attributes:
        taxel: the transducer.
        timer: the read-out.
    """

    taxel: CapacitiveTaxel
    timer: RcTimer = field(default_factory=RcTimer)

    def __post_init__(self) -> None:
        for name, kind in (("taxel", CapacitiveTaxel), ("timer", RcTimer)):
            if not isinstance(getattr(self, name), kind):
                got = type(getattr(self, name)).__name__
                raise InputError(f"{name} must be a {kind.__name__}, got {got}", field=name)

    def measure(self, pressure: ArrayLike, rng: np.random.Generator | None = None) -> TaxelReading:
        """Simulate one reading of ``pressure`` [Pa] (any shape); ``rng`` feeds the jitter."""
        return self.timer.to_counts(self.taxel.capacitance(pressure), rng)

    def pressure_from_counts(self, counts: ArrayLike, *, clip: bool = True) -> FloatArray:
        """Return the pressure [Pa] of counter values: count centre → C → exact inverse.

        Args:
            counts: counter values, any shape.
            clip: read capacitances below the rest value (quantization, noise) as 0 Pa.
        """
        c = self.timer.capacitance_from_counts(counts)
        return self.taxel.pressure_from_capacitance(c, clip=clip)
