r"""Strain gauges and Wheatstone bridges: the first stage of an F/T sensor's signal chain.

A foil strain gauge changes its resistance with strain ε [-] and with temperature; this module
uses the linear model (no cross term, gauge factor independent of temperature)::

    ΔR/R = GF·(ε + α_app·ΔT) + TCR·ΔT

with GF the gauge factor [-], α_app the apparent strain per kelvin [1/K] (thermal output from the
CTE mismatch between gauge and spring element), TCR the temperature coefficient of resistance
[1/K] and ΔT the temperature change [K].

Bridge layout and sign convention (every configuration)::

              +Vex
             /    \
           R2      R3
           /        \
      A ---          --- B        Vout = V_A − V_B = Vex·(R1/(R1+R2) − R4/(R3+R4))
           \        /
           R1      R4
             \    /
              GND

R1 and R3 are opposite arms, as are R2 and R4; R1 and R2 share node A. A resistance rise in R1 or
R3 raises Vout, one in R2 or R4 lowers it. With x = GF·ε and t = (GF·α_app + TCR)·ΔT:

* ``quarter``: R1 active (+ε), R2..R4 temperature-stable completion resistors of the gauge's
  nominal resistance: Vout = Vex·(x + t)/(4 + 2·(x + t)). Not linear, and drifts with ΔT.
* ``half`` (bending): R1 (+ε) and R2 (−ε) active, R3 and R4 completion resistors:
  Vout = Vex·x/(2·(1 + t)). Linear in ε; ΔT cancels at zero strain.
* ``full`` (bending): R1 (+ε), R2 (−ε), R3 (+ε), R4 (−ε): Vout = Vex·x/(1 + t).

ΔT applies to every active gauge. In the half and full bridges it raises adjacent arms equally,
so the output at zero strain is exactly 0 and only the sensitivity changes, by 1/(1 + t).

The linear approximation is Vout ≈ Vex·GF·ε·N/4 with N = 1, 2, 4 active arms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import InputError
from forcesense.ftsensor.validation import broadcast_with_temperature, finite_number

__all__ = ["StrainGauge", "WheatstoneBridge"]

_ACTIVE_ARMS = {"quarter": 1, "half": 2, "full": 4}
# Largest |Vout/Vex| a bridge can produce with positive resistances.
_MAX_RATIO = {"quarter": 0.5, "half": 0.5, "full": 1.0}


def _check_resistance(rel: FloatArray, what: str) -> None:
    """Raise InputError when a relative resistance change ΔR/R reaches −1 (R ≤ 0)."""
    if rel.size and np.min(rel) <= -1.0:
        raise InputError(
            f"{what} makes a gauge resistance non-positive (ΔR/R = {np.min(rel):.3g} ≤ −1); "
            "strain is dimensionless (1e-3 = 1000 µε) and ΔT is in K, check the units",
            field=what,
        )


@dataclass(frozen=True)
class StrainGauge:
    """A metal foil strain gauge.

    Attributes:
        gauge_factor: GF, relative resistance change per unit strain [-].
        resistance: nominal (unstrained, reference temperature) resistance R [Ω].
        tcr: temperature coefficient of resistance [1/K].
        apparent_strain_per_kelvin: α_app, the strain the gauge reports per kelvin of temperature
            change, from the CTE mismatch with the spring element [1/K].
    """

    gauge_factor: float = 2.0
    resistance: float = 350.0
    tcr: float = 0.0
    apparent_strain_per_kelvin: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gauge_factor", positive(self.gauge_factor, "gauge_factor"))
        object.__setattr__(self, "resistance", positive(self.resistance, "resistance", unit="Ω"))
        object.__setattr__(self, "tcr", finite_number(self.tcr, "tcr", "1/K"))
        object.__setattr__(
            self,
            "apparent_strain_per_kelvin",
            finite_number(self.apparent_strain_per_kelvin, "apparent_strain_per_kelvin", "1/K"),
        )

    def thermal_relative_change(self, delta_temperature: ArrayLike) -> FloatArray:
        """Return ΔR/R [-] from temperature alone: (GF·α_app + TCR)·ΔT.

        Args:
            delta_temperature: temperature change from the reference temperature [K], any shape.
        """
        dt = as_float_array(delta_temperature, "delta_temperature")
        return (self.gauge_factor * self.apparent_strain_per_kelvin + self.tcr) * dt

    def relative_resistance_change(
        self, strain: ArrayLike, delta_temperature: ArrayLike = 0.0
    ) -> FloatArray:
        """Return ΔR/R = GF·(ε + α_app·ΔT) + TCR·ΔT [-], element-wise.

        Args:
            strain: strain ε along the gauge's grid [-], any shape.
            delta_temperature: temperature change [K], broadcasting with strain.
        """
        eps, dt = broadcast_with_temperature(strain, "strain", delta_temperature)
        return self.gauge_factor * eps + self.thermal_relative_change(dt)

    def resistance_at(self, strain: ArrayLike, delta_temperature: ArrayLike = 0.0) -> FloatArray:
        """Return the gauge's resistance R·(1 + ΔR/R) [Ω], element-wise.

        Args:
            strain: strain ε along the gauge's grid [-], any shape.
            delta_temperature: temperature change [K], broadcasting with strain.
        """
        return self.resistance * (1.0 + self.relative_resistance_change(strain, delta_temperature))


@dataclass(frozen=True)
class WheatstoneBridge:
    """A Wheatstone bridge of strain gauges; see the module docstring for layout and signs.

    Attributes:
        configuration: ``"quarter"``, ``"half"`` or ``"full"`` (bending arrangements).
        gauge: the gauge used in every active arm; completion resistors have its nominal
            resistance and do not change with temperature.
        excitation: bridge excitation voltage Vex [V].
    """

    configuration: str = "full"
    gauge: StrainGauge = field(default_factory=StrainGauge)
    excitation: float = 5.0

    CONFIGURATIONS: ClassVar[tuple[str, ...]] = tuple(_ACTIVE_ARMS)

    def __post_init__(self) -> None:
        if self.configuration not in _ACTIVE_ARMS:
            raise InputError(
                f"configuration must be one of {', '.join(map(repr, _ACTIVE_ARMS))}, "
                f"got {self.configuration!r}",
                field="configuration",
            )
        if not isinstance(self.gauge, StrainGauge):
            raise InputError(
                f"gauge must be a StrainGauge, got {type(self.gauge).__name__}", field="gauge"
            )
        object.__setattr__(self, "excitation", positive(self.excitation, "excitation", unit="V"))

    @property
    def active_arms(self) -> int:
        """Number N of active arms [-]: 1 (quarter), 2 (half) or 4 (full)."""
        return _ACTIVE_ARMS[self.configuration]

    @property
    def sensitivity(self) -> float:
        """Linear sensitivity dVout/dε at zero strain and ΔT = 0: Vex·GF·N/4 [V]."""
        return self.excitation * self.gauge.gauge_factor * (self.active_arms / 4)

    def _x_t(self, strain: ArrayLike, delta_temperature: ArrayLike) -> tuple[FloatArray, ...]:
        eps, dt = broadcast_with_temperature(strain, "strain", delta_temperature)
        t = self.gauge.thermal_relative_change(dt)
        return self.gauge.gauge_factor * eps, t

    def arm_resistances(self, strain: ArrayLike, delta_temperature: ArrayLike = 0.0) -> FloatArray:
        """Return the resistances of R1..R4, shape ``strain.shape + (4,)`` [Ω].

        Args:
            strain: strain magnitude ε of the active gauges [-], any shape.
            delta_temperature: temperature change of the active gauges [K], broadcasting with
                strain.
        """
        x, t = self._x_t(strain, delta_temperature)
        signs = {"quarter": (1, 0, 0, 0), "half": (1, -1, 0, 0), "full": (1, -1, 1, -1)}
        rel = [s * x + t if s else np.zeros_like(x) for s in signs[self.configuration]]
        return self.gauge.resistance * (1.0 + np.stack(rel, axis=-1))

    def output(self, strain: ArrayLike, delta_temperature: ArrayLike = 0.0) -> FloatArray:
        """Return the exact (nonlinear) bridge output Vout [V], element-wise.

        Args:
            strain: strain magnitude ε of the active gauges [-], any shape; one value per bridge.
            delta_temperature: temperature change of the active gauges [K], broadcasting with
                strain.

        Raises:
            NonFiniteError: NaN/Inf in strain or delta_temperature.
            InputError: a gauge's resistance would be zero or negative.
        """
        x, t = self._x_t(strain, delta_temperature)
        if self.configuration == "quarter":
            r = x + t
            _check_resistance(r, "strain")
            return self.excitation * r / (4.0 + 2.0 * r)
        _check_resistance(t - np.abs(x), "strain")
        return self.excitation * (x * (self.active_arms / 4)) / (1.0 + t)

    def output_linear(self, strain: ArrayLike) -> FloatArray:
        """Return the linear approximation Vout ≈ Vex·GF·ε·N/4 [V] (ΔT ignored).

        Args:
            strain: strain magnitude ε of the active gauges [-], any shape.
        """
        x = self.gauge.gauge_factor * as_float_array(strain, "strain")
        return self.excitation * (x * (self.active_arms / 4))

    def nonlinearity(self, strain: ArrayLike) -> FloatArray:
        """Return the relative error (linear − exact)/exact of the linear approximation [-].

        It is GF·ε/2 for a quarter bridge (0.1 % at 1000 µε with GF = 2) and exactly 0 for the
        half and full bending bridges; ΔT = 0.

        Args:
            strain: strain magnitude ε of the active gauges [-], any shape.
        """
        x = self.gauge.gauge_factor * as_float_array(strain, "strain")
        _check_resistance(x if self.configuration == "quarter" else -np.abs(x), "strain")
        return x / 2.0 if self.configuration == "quarter" else np.zeros_like(x)

    def strain_from_output(
        self, volts: ArrayLike, delta_temperature: ArrayLike = 0.0
    ) -> FloatArray:
        """Return the strain ε [-] that gives the output ``volts``: the exact, closed-form inverse.

        Args:
            volts: bridge output Vout [V], any shape.
            delta_temperature: temperature change of the active gauges [K], broadcasting with
                ``volts``.

        Raises:
            InputError: |Vout| is beyond what the bridge can produce (Vex/2 for quarter and half,
                Vex for full), or ΔT makes a gauge resistance non-positive.
        """
        v, dt = broadcast_with_temperature(volts, "volts", delta_temperature)
        v = v / self.excitation
        t = self.gauge.thermal_relative_change(dt)
        _check_resistance(t, "delta_temperature")
        limit = _MAX_RATIO[self.configuration]
        if v.size and np.max(np.abs(v)) >= limit:
            raise InputError(
                f"volts holds |Vout| = {np.max(np.abs(v)) * self.excitation:.6g} V, but a "
                f"{self.configuration} bridge cannot exceed {limit * self.excitation:.6g} V "
                f"(excitation {self.excitation:.6g} V); check the excitation and amplifier gain",
                field="volts",
            )
        if self.configuration == "quarter":
            x = 4.0 * v / (1.0 - 2.0 * v) - t
        else:
            x = v * (1.0 + t) / (self.active_arms / 4)
        return x / self.gauge.gauge_factor

    def strain_from_output_linear(self, volts: ArrayLike) -> FloatArray:
        """Return ε ≈ 4·Vout/(Vex·GF·N) [-], the inverse of :meth:`output_linear`.

        Args:
            volts: bridge output Vout [V], any shape.
        """
        return as_float_array(volts, "volts") / self.sensitivity
