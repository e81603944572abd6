"""Amplifier, analog-to-digital converter and the whole gauge signal chain of an F/T sensor.

The chain, per gauge channel, is::

    strain ε ──(+ strain noise)──> Wheatstone bridge ──> amplifier (gain, offset, + noise) ──> ADC

Noise is drawn only from the :class:`numpy.random.Generator` the caller passes (no global RNG):
first the strain noise, then the amplifier noise, each only when its rms is nonzero. Samples the
ADC clips are flagged in :attr:`ChainReading.clipped`; they are never dropped or hidden, and
:meth:`SignalChain.counts_to_strain` converts them like any other code (to the strain of the
rail), so callers must apply the mask.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forcesense._validate import FloatArray, as_float_array, gaussian_noise, positive
from forcesense.errors import GeometryError, InputError
from forcesense.ftsensor.bridge import StrainGauge, WheatstoneBridge
from forcesense.ftsensor.validation import broadcast_with_temperature, finite_number

__all__ = ["Adc", "Amplifier", "ChainReading", "SignalChain"]


@dataclass(frozen=True)
class Amplifier:
    """A bridge amplifier: v_out = gain·v_in + offset + noise.

    Attributes:
        gain: voltage gain [V/V].
        offset: output-referred offset [V].
        noise_rms: output-referred white noise, standard deviation per sample [V].
    """

    gain: float
    offset: float = 0.0
    noise_rms: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", positive(self.gain, "gain", unit="V/V"))
        object.__setattr__(self, "offset", finite_number(self.offset, "offset", "V"))
        rms = positive(self.noise_rms, "noise_rms", allow_zero=True, unit="V")
        object.__setattr__(self, "noise_rms", rms)

    def amplify(self, volts: ArrayLike, rng: np.random.Generator | None = None) -> FloatArray:
        """Return gain·volts + offset [V], plus output noise drawn from ``rng``.

        Args:
            volts: amplifier input [V], any shape.
            rng: random generator; required when ``noise_rms`` is nonzero.
        """
        v = as_float_array(volts, "volts")
        noise = gaussian_noise(rng, self.noise_rms, v.shape, "noise_rms")
        return self.gain * v + self.offset + noise

    def input_from_output(self, volts: ArrayLike) -> FloatArray:
        """Return (volts − offset)/gain [V], the noise-free inverse of :meth:`amplify`.

        Args:
            volts: amplifier output [V], any shape.
        """
        return (as_float_array(volts, "volts") - self.offset) / self.gain


@dataclass(frozen=True)
class Adc:
    """An ideal ``bits``-bit converter with 2^bits codes over [v_min, v_max).

    LSB = (v_max − v_min)/2^bits; code k reconstructs to v_min + k·LSB (the center of its bin),
    and an input is rounded to the nearest level, ties upwards (mid-tread: for a symmetric range
    0 V is code 2^(bits−1) exactly, as in a two's-complement converter, and v_max itself lies one
    LSB above the top code). Codes are clipped to [0, 2^bits − 1]; a sample is flagged clipped
    exactly when its quantization error would exceed LSB/2, i.e. outside
    [v_min − LSB/2, v_max − LSB/2).

    Attributes:
        bits: resolution, an integer in 2..32 [bit].
        v_min: lower end of the input range [V].
        v_max: upper end of the input range [V].
    """

    bits: int
    v_min: float
    v_max: float

    def __post_init__(self) -> None:
        if isinstance(self.bits, bool) or not isinstance(self.bits, numbers.Integral):
            raise InputError(
                f"bits must be an integer in 2..32, got {self.bits!r} ({type(self.bits).__name__})",
                field="bits",
            )
        if not 2 <= int(self.bits) <= 32:
            raise InputError(f"bits must be an integer in 2..32, got {self.bits}", field="bits")
        object.__setattr__(self, "bits", int(self.bits))
        lo, hi = finite_number(self.v_min, "v_min", "V"), finite_number(self.v_max, "v_max", "V")
        if hi <= lo:
            raise GeometryError(
                f"v_max must exceed v_min [V], got v_min={lo}, v_max={hi}; "
                "swap them or widen the range",
                field="v_max",
            )
        object.__setattr__(self, "v_min", lo)
        object.__setattr__(self, "v_max", hi)

    @property
    def n_codes(self) -> int:
        """Number of codes, 2^bits [-]."""
        return 1 << self.bits

    @property
    def lsb(self) -> float:
        """Width of one code bin, (v_max − v_min)/2^bits [V]."""
        return (self.v_max - self.v_min) / self.n_codes

    def to_counts(self, volts: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
        """Quantize ``volts`` [V]; return (codes as int64, clipped mask), both of its shape."""
        v = as_float_array(volts, "volts")
        raw = np.floor((v - self.v_min) / self.lsb + 0.5)
        clipped = (raw < 0) | (raw > self.n_codes - 1)
        return np.clip(raw, 0, self.n_codes - 1).astype(np.int64), np.asarray(clipped)

    def to_volts(self, counts: ArrayLike) -> FloatArray:
        """Return v_min + counts·LSB [V], the center of each code's bin.

        Args:
            counts: integer codes in 0..2^bits − 1, any shape.

        Raises:
            InputError: a code is not an integer or lies outside 0..2^bits − 1.
        """
        c = as_float_array(counts, "counts")
        if np.any(c != np.round(c)) or np.any((c < 0) | (c > self.n_codes - 1)):
            raise InputError(
                f"counts must be integers in 0..{self.n_codes - 1} for a {self.bits}-bit ADC",
                field="counts",
            )
        return self.v_min + c * self.lsb


@dataclass(frozen=True, eq=False)
class ChainReading:
    """ADC codes of one acquisition, with the clipping mask (both read-only).

    Attributes:
        counts: ADC codes [-], int64, the shape of the strain that was measured (broadcast
            with delta_temperature).
        clipped: True where the ADC saturated; those codes do not represent the strain.
    """

    counts: NDArray[np.int64]
    clipped: NDArray[np.bool_]

    def __post_init__(self) -> None:
        for name in ("counts", "clipped"):
            arr = np.array(getattr(self, name), dtype=np.int64 if name == "counts" else bool)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def any_clipped(self) -> bool:
        """Whether any sample saturated the ADC."""
        return bool(np.any(self.clipped))


@dataclass(frozen=True)
class SignalChain:
    """One gauge channel: bridge, amplifier and ADC, plus gauge-level strain noise.

    Attributes:
        bridge: the Wheatstone bridge.
        amplifier: the bridge amplifier.
        adc: the converter digitizing the amplifier's output.
        strain_noise_rms: white strain noise at the gauge, standard deviation per sample [-]
            (1e-6 = 1 µε).
    """

    bridge: WheatstoneBridge
    amplifier: Amplifier
    adc: Adc
    strain_noise_rms: float = 0.0

    def __post_init__(self) -> None:
        for name, kind in (("bridge", WheatstoneBridge), ("amplifier", Amplifier), ("adc", Adc)):
            if not isinstance(getattr(self, name), kind):
                got = type(getattr(self, name)).__name__
                raise InputError(f"{name} must be a {kind.__name__}, got {got}", field=name)
        rms = positive(self.strain_noise_rms, "strain_noise_rms", allow_zero=True, unit="-")
        object.__setattr__(self, "strain_noise_rms", rms)

    @classmethod
    def for_strain_range(
        cls,
        max_strain: float,
        *,
        bits: int = 16,
        configuration: str = "full",
        excitation: float = 5.0,
        headroom: float = 1.2,
        strain_noise_rms: float = 1e-6,
        gauge: StrainGauge | None = None,
        adc_range: float = 10.0,
        amplifier_noise_rms: float = 0.0,
    ) -> SignalChain:
        """Build a chain whose bipolar ADC [−adc_range, adc_range) just fits ±max_strain·headroom.

        The gain is chosen so that the larger of |Vout(±max_strain·headroom)| (exact bridge
        output) maps to the top ADC code, so both ends convert without clipping.

        Args:
            max_strain: largest expected strain magnitude [-].
            bits: ADC resolution [bit].
            configuration: bridge configuration, ``"quarter"``, ``"half"`` or ``"full"``.
            excitation: bridge excitation [V].
            headroom: range margin factor, at least 1 [-].
            strain_noise_rms: gauge-level strain noise [-].
            gauge: the strain gauge; the default :class:`StrainGauge` (GF 2, 350 Ω) if None.
            adc_range: ADC full scale, the input range is [−adc_range, adc_range) [V].
            amplifier_noise_rms: output-referred amplifier noise [V].
        """
        peak = positive(max_strain, "max_strain") * positive(headroom, "headroom")
        if headroom < 1.0:
            raise InputError(f"headroom must be at least 1, got {headroom}", field="headroom")
        gauge = StrainGauge() if gauge is None else gauge
        bridge = WheatstoneBridge(configuration, gauge, excitation)
        adc = Adc(bits, -positive(adc_range, "adc_range", unit="V"), adc_range)
        v_peak = float(np.max(np.abs(bridge.output([peak, -peak]))))
        gain = (adc.v_max - adc.lsb) / v_peak
        return cls(bridge, Amplifier(gain, noise_rms=amplifier_noise_rms), adc, strain_noise_rms)

    @property
    def strain_per_count(self) -> float:
        """Strain of one ADC code near zero strain, LSB/(gain·Vex·GF·N/4) [-]."""
        return self.adc.lsb / (self.amplifier.gain * self.bridge.sensitivity)

    def measure(
        self,
        strain: ArrayLike,
        rng: np.random.Generator | None = None,
        delta_temperature: ArrayLike = 0.0,
    ) -> ChainReading:
        """Simulate one acquisition of ``strain`` [-] (any shape, e.g. (N, n_channels)).

        Args:
            strain: true strain magnitude of each bridge's active gauges [-].
            rng: random generator; required when strain or amplifier noise is nonzero.
            delta_temperature: temperature change of the gauges [K], broadcasting with strain.

        Raises:
            InputError: noise is configured but ``rng`` is not a numpy Generator.
        """
        eps, dt = broadcast_with_temperature(strain, "strain", delta_temperature)
        eps = eps + gaussian_noise(rng, self.strain_noise_rms, eps.shape, "strain_noise_rms")
        volts = self.amplifier.amplify(self.bridge.output(eps, dt), rng)
        return ChainReading(*self.adc.to_counts(volts))

    def noise_free_counts(
        self, strain: ArrayLike, delta_temperature: ArrayLike = 0.0
    ) -> ChainReading:
        """Return the reading of ``strain`` [-] with every noise source off (offset kept).

        Args:
            strain: true strain magnitude of each bridge's active gauges [-], any shape.
            delta_temperature: temperature change of the gauges [K], broadcasting with strain.
        """
        quiet_amp = Amplifier(self.amplifier.gain, self.amplifier.offset)
        volts = quiet_amp.amplify(self.bridge.output(strain, delta_temperature))
        return ChainReading(*self.adc.to_counts(volts))

    def counts_to_strain(self, counts: ArrayLike, delta_temperature: ArrayLike = 0.0) -> FloatArray:
        """Return the strain [-] of ADC codes: code center → amplifier input → exact bridge inverse.

        Clipped codes convert to the strain of the rail they hit; mask them with
        :attr:`ChainReading.clipped`.

        Args:
            counts: ADC codes in 0..2^bits − 1, any shape.
            delta_temperature: temperature change assumed for the gauges [K], broadcasting with
                ``counts``.
        """
        bridge_volts = self.amplifier.input_from_output(self.adc.to_volts(counts))
        return self.bridge.strain_from_output(bridge_volts, delta_temperature)
