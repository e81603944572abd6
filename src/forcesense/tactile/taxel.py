r"""Physics of one taxel and its read-out: capacitive and piezoresistive.

Two transducers, each with a forward chain (load → physics → read-out counts) and its inverse
(counts → electrical quantity → load):

* **Capacitive** (:class:`CapacitiveTaxel`, :class:`RcTimer`, :class:`CapacitiveChain`): two
  rectangular electrodes of width a and length b [m] on either side of a compressible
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
* **Piezoresistive** (:class:`ForceSensingResistor`, :class:`PiezoresistiveChain`): a
  force-sensing resistor whose conductance is a power law in force F [N], in parallel with
  its no-load resistance R_off [Ω] so that R(0) = R_off is finite::

      1/R(F) = 1/R_off + (1/R0)·(F/F0)^n

  read through a voltage divider (FSR on the supply side, R_m to ground:
  V = V_s·R_m/(R_m + R(F))) and an ADC. Hysteresis (a relative play operator on the force)
  and creep (log-time conductance growth under load) are options.

Per-taxel calibration, taring and dead or stuck taxels: :mod:`forcesense.tactile.calibration`.
Noise is drawn only from the :class:`numpy.random.Generator` the caller passes.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forcesense._validate import FloatArray, as_float_array, gaussian_noise, positive
from forcesense.errors import GeometryError, InputError

__all__ = [
    "EPSILON_0",
    "CapacitiveChain",
    "CapacitiveTaxel",
    "ForceSensingResistor",
    "PiezoresistiveChain",
    "RcTimer",
    "TaxelReading",
]

EPSILON_0 = 8.8541878188e-12
"""Vacuum permittivity ε0 [F/m] (CODATA 2022)."""

_BISECTION_STEPS = 80  # halves ε_lim < 1 down to below one ulp of any ε in [0, 1)


def _fraction(value: float, name: str, *, allow_zero: bool) -> float:
    """Return ``value`` as float after checking 0 < value < 1 (0 allowed if ``allow_zero``)."""
    v = positive(value, name, allow_zero=allow_zero, unit="-")
    if v >= 1.0:
        raise GeometryError(f"{name} [-] must be below 1, got {v}", field=name)
    return v


def _non_negative(value: ArrayLike, name: str, unit: str) -> FloatArray:
    """Return ``value`` as a finite float array, refusing negative entries."""
    arr = as_float_array(value, name)
    if arr.size and np.min(arr) < 0:
        raise InputError(
            f"{name} [{unit}] must be non-negative, got minimum {np.min(arr):.6g}", field=name
        )
    return arr


def _check_bits(bits: int, name: str, lo: int, hi: int) -> int:
    if isinstance(bits, bool) or not isinstance(bits, numbers.Integral) or not lo <= bits <= hi:
        raise InputError(f"{name} must be an integer in {lo}..{hi}, got {bits!r}", field=name)
    return int(bits)


def _check_codes(counts: ArrayLike, n_codes: int) -> FloatArray:
    c = as_float_array(counts, "counts")
    if np.any(c != np.round(c)) or np.any((c < 0) | (c > n_codes - 1)):
        raise InputError(f"counts must be integers in 0..{n_codes - 1}", field="counts")
    return c


@dataclass(frozen=True, eq=False)
class TaxelReading:
    """Counts of one acquisition, with the saturation mask (both read-only).

    Attributes:
        counts: counter or ADC codes [counts], int64, the shape of the load that was measured.
        saturated: True where the code was clipped at 0 or at the top code; those codes do not
            represent the load.
    """

    counts: NDArray[np.int64]
    saturated: NDArray[np.bool_]

    def __post_init__(self) -> None:
        for name, dtype in (("counts", np.int64), ("saturated", np.bool_)):
            arr = np.array(getattr(self, name), dtype=dtype)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)


# --- capacitive taxel ------------------------------------------------------------------------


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
        lim = _fraction(self.strain_limit, "strain_limit", allow_zero=False)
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
        p = _non_negative(pressure, "pressure", "Pa")
        lim = self.strain_limit
        return p * lim / (self.youngs_modulus * lim + p)

    def pressure_from_strain(self, strain: ArrayLike) -> FloatArray:
        """Return p = E·ε/(1 − ε/ε_lim) [Pa], the inverse of :meth:`strain`.

        Args:
            strain: compressive strain in [0, ε_lim) [-], any shape.
        """
        eps = _non_negative(strain, "strain", "-")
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
        rho = _fraction(self.threshold_ratio, "threshold_ratio", allow_zero=False)
        object.__setattr__(self, "threshold_ratio", rho)
        for name, unit in (("stray_capacitance", "F"), ("jitter_rms", "s")):
            object.__setattr__(
                self, name, positive(getattr(self, name), name, allow_zero=True, unit=unit)
            )
        object.__setattr__(
            self, "counter_bits", _check_bits(self.counter_bits, "counter_bits", 2, 48)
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
        c = _non_negative(capacitance, "capacitance", "F")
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
        n = _check_codes(counts, self.max_count + 1)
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


# --- piezoresistive taxel --------------------------------------------------------------------


@dataclass(frozen=True)
class ForceSensingResistor:
    """A force-sensing resistor: 1/R = 1/R_off + (1/R0)·(F/F0)^n (module docstring).

    Options along a stream of samples (axis 0), both off by default:

    * hysteresis h: the force seen by the material is a relative play operator of the applied
      force, F_eff,k = clip(F_eff,k−1, (1 − h)·F_k, (1 + h)·F_k) from F_eff = 0 at rest, so the
      loading branch is (1 − h)·F, the unloading branch (1 + h)·F (more conductance on the
      way down, as in real FSRs), rate-independent, and F_eff = 0 whenever F = 0.
    * creep c: under load the power-law conductance grows as 1 + c·ln(1 + t_load/τ), with
      t_load [s] the time since the current load episode began (F_eff > 0; it restarts after
      an unloaded sample).

    Attributes:
        r0: resistance of the power-law branch at F0 [Ω].
        f0: reference force F0 [N].
        exponent: n > 0 [-].
        r_off: no-load (parallel) resistance R_off [Ω].
        hysteresis: h in [0, 1) [-].
        creep_rate: c ≥ 0, conductance gain per e-fold of load time [-].
        creep_time: τ [s].
    """

    r0: float = 10e3
    f0: float = 1.0
    exponent: float = 0.9
    r_off: float = 10e6
    hysteresis: float = 0.0
    creep_rate: float = 0.0
    creep_time: float = 1.0

    def __post_init__(self) -> None:
        for name, unit in (
            ("r0", "Ω"),
            ("f0", "N"),
            ("exponent", "-"),
            ("r_off", "Ω"),
            ("creep_time", "s"),
        ):
            object.__setattr__(self, name, positive(getattr(self, name), name, unit=unit))
        object.__setattr__(
            self, "hysteresis", _fraction(self.hysteresis, "hysteresis", allow_zero=True)
        )
        rate = positive(self.creep_rate, "creep_rate", allow_zero=True, unit="-")
        object.__setattr__(self, "creep_rate", rate)

    def conductance(self, force: ArrayLike) -> FloatArray:
        """Return the static conductance 1/R_off + (1/R0)·(F/F0)^n [S] (no hysteresis, creep).

        Args:
            force: normal force F ≥ 0 [N], any shape.
        """
        f = _non_negative(force, "force", "N")
        return 1.0 / self.r_off + (f / self.f0) ** self.exponent / self.r0

    def resistance(self, force: ArrayLike) -> FloatArray:
        """Return the static resistance R(F) [Ω]; R(0) = R_off.

        Args:
            force: normal force F ≥ 0 [N], any shape.
        """
        return 1.0 / self.conductance(force)

    def force_from_resistance(self, resistance: ArrayLike, *, clip: bool = False) -> FloatArray:
        """Return F = F0·(R0·(1/R − 1/R_off))^(1/n) [N], the exact inverse of :meth:`resistance`.

        Args:
            resistance: R > 0 [Ω], any shape; ``inf`` (open circuit) is allowed.
            clip: read R above R_off (noise, quantization) as 0 N instead of raising.

        Raises:
            InputError: R ≤ 0, or R > R_off without ``clip``.
        """
        r = as_float_array(resistance, "resistance", finite=False)
        if np.any(np.isnan(r)) or (r.size and np.min(r) <= 0):
            raise InputError("resistance [Ω] must be positive (inf allowed)", field="resistance")
        g = 1.0 / r - 1.0 / self.r_off
        if not clip and g.size and np.min(g) < 0:
            raise InputError(
                f"resistance {np.max(r):.6g} Ω exceeds the no-load resistance {self.r_off:.6g} Ω; "
                "pass clip=True to read it as 0 N",
                field="resistance",
            )
        return self.f0 * (np.maximum(g, 0.0) * self.r0) ** (1.0 / self.exponent)

    def effective_force(self, force: ArrayLike) -> FloatArray:
        """Return the play-operator force F_eff [N] of a stream ``force`` (samples on axis 0).

        Identity when ``hysteresis`` is 0; a 0-d force is one sample from rest (loading branch).

        Args:
            force: applied force F ≥ 0 [N], shape (N,) or (N, ...) , or a scalar.
        """
        f = _non_negative(force, "force", "N")
        if self.hysteresis == 0.0:
            return f
        h = self.hysteresis
        stream = np.atleast_1d(f)
        out = np.empty_like(stream)
        state = np.zeros(stream.shape[1:])
        for k in range(stream.shape[0]):
            state = np.clip(state, (1.0 - h) * stream[k], (1.0 + h) * stream[k])
            out[k] = state
        return out.reshape(f.shape)

    def creep_factor(self, force: ArrayLike, time: ArrayLike) -> FloatArray:
        """Return 1 + c·ln(1 + t_load/τ) [-] for a stream (samples on axis 0).

        Args:
            force: force F ≥ 0 [N], shape (N,) or (N, ...); load episodes are runs of F > 0.
            time: sample times [s], shape (N,), strictly increasing.
        """
        f = np.atleast_1d(_non_negative(force, "force", "N"))
        t = as_float_array(time, "time", shape=(f.shape[0],))
        if np.any(np.diff(t) <= 0):
            raise InputError("time [s] must be strictly increasing", field="time")
        onset = np.full(f.shape[1:], t[0])
        loaded_before = np.zeros(f.shape[1:], dtype=bool)
        out = np.empty_like(f)
        for k in range(f.shape[0]):
            loaded = f[k] > 0
            onset = np.where(loaded & ~loaded_before, t[k], onset)
            t_load = np.where(loaded, t[k] - onset, 0.0)
            out[k] = 1.0 + self.creep_rate * np.log1p(t_load / self.creep_time)
            loaded_before = loaded
        return out

    def resistance_history(self, force: ArrayLike, time: ArrayLike | None = None) -> FloatArray:
        """Return R [Ω] along a stream with hysteresis and creep (samples on axis 0).

        Args:
            force: applied force F ≥ 0 [N], a scalar or shape (N, ...).
            time: sample times [s], shape (N,); required when ``creep_rate`` > 0.
        """
        f_eff = self.effective_force(force)
        branch = (f_eff / self.f0) ** self.exponent / self.r0
        if self.creep_rate > 0.0:
            if time is None:
                raise InputError("creep_rate > 0 needs the sample times [s]", field="time")
            branch = branch * self.creep_factor(f_eff, time).reshape(f_eff.shape)
        return 1.0 / (1.0 / self.r_off + branch)


@dataclass(frozen=True)
class PiezoresistiveChain:
    """An FSR in a voltage divider read by an ADC: force [N] → R [Ω] → V [V] → counts.

    V = V_s·R_m/(R_m + R); the ADC has 2^bits codes over [0, v_ref), LSB = v_ref/2^bits,
    rounds to the nearest level (code k ↔ k·LSB, error ≤ LSB/2) and clips to 0..2^bits − 1.
    The inverse counts → V → R = R_m·(V_s/V − 1) → F is the static law: hysteresis and creep
    are not undone, so it returns the effective force the material saw.

    Attributes:
        fsr: the force-sensing resistor.
        load_resistance: R_m [Ω].
        supply: divider supply V_s [V].
        bits: ADC resolution [bit], 2..32.
        v_ref: ADC full scale [V]; ``None`` means ratiometric, v_ref = V_s.
        noise_rms: white noise at the ADC input, std per sample [V].
    """

    fsr: ForceSensingResistor = field(default_factory=ForceSensingResistor)
    load_resistance: float = 10e3
    supply: float = 3.3
    bits: int = 12
    v_ref: float | None = None
    noise_rms: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.fsr, ForceSensingResistor):
            got = type(self.fsr).__name__
            raise InputError(f"fsr must be a ForceSensingResistor, got {got}", field="fsr")
        r_m = positive(self.load_resistance, "load_resistance", unit="Ω")
        object.__setattr__(self, "load_resistance", r_m)
        object.__setattr__(self, "supply", positive(self.supply, "supply", unit="V"))
        object.__setattr__(self, "bits", _check_bits(self.bits, "bits", 2, 32))
        v_ref = self.supply if self.v_ref is None else positive(self.v_ref, "v_ref", unit="V")
        object.__setattr__(self, "v_ref", v_ref)
        rms = positive(self.noise_rms, "noise_rms", allow_zero=True, unit="V")
        object.__setattr__(self, "noise_rms", rms)

    @property
    def lsb(self) -> float:
        """ADC step v_ref/2^bits [V]."""
        v_ref = self.supply if self.v_ref is None else self.v_ref
        return v_ref / (1 << self.bits)

    def divider_voltage(self, resistance: ArrayLike) -> FloatArray:
        """Return V = V_s·R_m/(R_m + R) [V] for FSR resistances R > 0 [Ω]."""
        r = as_float_array(resistance, "resistance")
        if r.size and np.min(r) <= 0:
            raise InputError("resistance [Ω] must be positive", field="resistance")
        return self.supply * self.load_resistance / (self.load_resistance + r)

    def voltage(self, force: ArrayLike, time: ArrayLike | None = None) -> FloatArray:
        """Return the noise-free divider voltage [V] of a force stream (see ``resistance_history``).

        Args:
            force: applied force F ≥ 0 [N], a scalar or shape (N, ...).
            time: sample times [s], shape (N,); needed for creep.
        """
        return self.divider_voltage(self.fsr.resistance_history(force, time))

    def measure(
        self,
        force: ArrayLike,
        rng: np.random.Generator | None = None,
        time: ArrayLike | None = None,
    ) -> TaxelReading:
        """Simulate the ADC codes of a force stream [N]; ``rng`` feeds the input noise.

        Args:
            force: applied force F ≥ 0 [N], a scalar or shape (N, ...).
            rng: random generator; required when ``noise_rms`` > 0.
            time: sample times [s], shape (N,); needed for creep.
        """
        v = self.voltage(force, time)
        v = v + gaussian_noise(rng, self.noise_rms, v.shape, "noise_rms")
        raw = np.floor(v / self.lsb + 0.5)
        top = (1 << self.bits) - 1
        return TaxelReading(np.clip(raw, 0, top).astype(np.int64), (raw < 0) | (raw > top))

    def volts_from_counts(self, counts: ArrayLike) -> FloatArray:
        """Return k·LSB [V] for ADC codes k in 0..2^bits − 1."""
        return _check_codes(counts, 1 << self.bits) * self.lsb

    def force_from_counts(self, counts: ArrayLike, *, clip: bool = True) -> FloatArray:
        """Return the force [N] of ADC codes: V → R = R_m·(V_s/V − 1) → static inverse law.

        Args:
            counts: ADC codes, any shape.
            clip: read voltages below the no-load level (code 0 included) as 0 N.

        Raises:
            InputError: a voltage at or above V_s, which no finite resistance gives.
        """
        v = self.volts_from_counts(counts)
        if v.size and np.max(v) >= self.supply:
            raise InputError(
                f"counts give {np.max(v):.6g} V ≥ supply {self.supply:.6g} V; check v_ref",
                field="counts",
            )
        with np.errstate(divide="ignore"):
            r = self.load_resistance * (self.supply / v - 1.0)
        return self.fsr.force_from_resistance(r, clip=clip)
