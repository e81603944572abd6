r"""A piezoresistive taxel and its voltage-divider and ADC read-out.

:class:`ForceSensingResistor` (the transducer) and :class:`PiezoresistiveChain` (divider and
ADC, force → counts and back).

A force-sensing resistor whose conductance is a power law in force F [N], in parallel with
its no-load resistance R_off [Ω] so that R(0) = R_off is finite::

    1/R(F) = 1/R_off + (1/R0)·(F/F0)^n

read through a voltage divider (FSR on the supply side, R_m to ground:
V = V_s·R_m/(R_m + R(F))) and an ADC. Hysteresis (a relative play operator on the force)
and creep (log-time conductance growth under load) are options.

Noise is drawn only from the :class:`numpy.random.Generator` the caller passes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, gaussian_noise, positive
from forcesense.errors import InputError
from forcesense.tactile.checks import fraction, non_negative
from forcesense.tactile.taxel.reading import TaxelReading, check_bits, check_codes

__all__ = ["ForceSensingResistor", "PiezoresistiveChain"]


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
            self, "hysteresis", fraction(self.hysteresis, "hysteresis", allow_zero=True)
        )
        rate = positive(self.creep_rate, "creep_rate", allow_zero=True, unit="-")
        object.__setattr__(self, "creep_rate", rate)

    def conductance(self, force: ArrayLike) -> FloatArray:
        """Return the static conductance 1/R_off + (1/R0)·(F/F0)^n [S] (no hysteresis, creep).

        Args:
            force: normal force F ≥ 0 [N], any shape.
        """
        f = non_negative(force, "force", "N")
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
        f = non_negative(force, "force", "N")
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
        f = np.atleast_1d(non_negative(force, "force", "N"))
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
        object.__setattr__(self, "bits", check_bits(self.bits, "bits", 2, 32))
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
        return check_codes(counts, 1 << self.bits) * self.lsb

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
