"""Causal, streaming filters for the estimators: velocity low-pass and filtered differentiation.

Both filters are discretized exactly for a zero-order-hold input over each step of length h
(the TRUE time between two samples), so a late sample or a gap changes the coefficients instead
of the filter's time constant. Each filter keeps its state in preallocated arrays and works on
any number of channels at once (a stacked vector).

**First-order low-pass** (:class:`LowPass`), cutoff f_c [Hz], ω = 2π·f_c::

    y' = ω·(u − y)            →   y_k = y_{k−1} + (1 − e^{−ω·h})·(u_k − y_{k−1})

DC gain 1, −3 dB at f_c, group delay at low frequency 1/ω (8 ms at 20 Hz).

**Critically damped second-order low-pass with derivative** (:class:`FilteredDerivative`)::

    y'' = ω²·(u − y) − 2ω·y'     (ζ = 1, H(s) = ω²/(s + ω)²)

Outputs y (the smoothed signal) and y' (its derivative: H(s)·s, a band-limited differentiator).
With e = y − u, u held over the step, E = e^{−ω·h}::

    e_k  = (1 + ω·h)·E·e_{k−1} + h·E·y'_{k−1}
    y'_k = −ω²·h·E·e_{k−1} + (1 − ω·h)·E·y'_{k−1}

The −3 dB frequency is 0.644·f_c, the low-frequency group delay 2/ω (16 ms at f_c = 20 Hz), the
same for y and y', so signals filtered by the same filter stay aligned in time.

:func:`noise_gain` gives the output noise std of a filter chain for white input noise (the
square root of the sum of its squared impulse response at the nominal period), which the
estimators use to propagate sensor noise into the std of τ_ext.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from forcesense._core import lowpass_exact
from forcesense._validate import FloatArray, positive

__all__ = ["FilteredDerivative", "LowPass", "noise_gain"]


class LowPass:
    """First-order low-pass over ``n`` channels, exact for each step's h (module docstring).

    Args:
        cutoff: f_c [Hz], > 0.
        n: number of channels.
    """

    def __init__(self, cutoff: float, n: int) -> None:
        self.cutoff = positive(cutoff, "cutoff", unit="Hz")
        self.omega = 2.0 * math.pi * self.cutoff
        self.y: FloatArray = np.zeros(n)
        self._h = -1.0
        self._b = 0.0
        self._started = False

    @property
    def delay(self) -> float:
        """Low-frequency group delay 1/ω [s]."""
        return 1.0 / self.omega

    def reset(self) -> None:
        """Forget the state; the next input initializes it."""
        self._started = False

    def propose(self, u: FloatArray, h: float) -> FloatArray:
        """The output for sample ``u`` arriving h [s] after the previous one, not yet kept.

        The first sample after :meth:`reset` gives ``u`` itself (no start-up transient).
        Call :meth:`accept` with the result to advance the filter.
        """
        if not self._started:
            return np.array(u, dtype=float)
        if h != self._h:
            self._h, self._b = h, -math.expm1(-self.omega * h)
        y = self.y
        return y + self._b * (u - y)

    def accept(self, y: FloatArray) -> None:
        """Keep ``y`` (from :meth:`propose`) as the filter's state."""
        self.y = y
        self._started = True

    def step(self, u: FloatArray, h: float) -> FloatArray:
        """:meth:`propose` then :meth:`accept`; return y."""
        y = self.propose(u, h)
        self.accept(y)
        return y

    def propose_many(self, u: FloatArray, h: FloatArray) -> tuple[FloatArray, tuple] | None:
        """:meth:`step` over samples ``u`` (N, n) at intervals ``h`` (N,) [s], state unchanged.

        Returns the outputs (N, n) and the state for :meth:`accept_many`; None before the
        first sample (that one gives ``u`` itself: step it).
        """
        if not self._started:
            return None
        y, h_last, b = lowpass_exact(h, self.omega, u, self.y, self._h, self._b)
        return y, (y[-1].copy() if len(y) else self.y, h_last, b)

    def accept_many(self, state: tuple) -> None:
        """Keep the state of :meth:`propose_many` (its last output, interval and factor)."""
        self.y, self._h, self._b = state


class FilteredDerivative:
    """Critically damped 2nd-order low-pass giving y and y' of ``n`` channels (module docstring).

    Args:
        cutoff: f_c = ω/2π [Hz], > 0.
        n: number of channels.
    """

    def __init__(self, cutoff: float, n: int) -> None:
        self.cutoff = positive(cutoff, "cutoff", unit="Hz")
        self.omega = 2.0 * math.pi * self.cutoff
        self.y: FloatArray = np.zeros(n)
        self.dy: FloatArray = np.zeros(n)
        self._e: FloatArray = np.zeros(n)
        self._h = -1.0
        self._c = (0.0, 0.0, 0.0, 0.0)
        self._started = False

    @property
    def delay(self) -> float:
        """Low-frequency group delay 2/ω [s] of both outputs."""
        return 2.0 / self.omega

    def reset(self) -> None:
        """Forget the state; the next input initializes it (y = u, y' = 0)."""
        self._started = False

    def coefficients(self, h: float) -> tuple[float, float, float, float]:
        """(c_ee, c_ed, c_de, c_dd) of the exact step of length h [s] (module docstring)."""
        w = self.omega
        E = math.exp(-w * h)
        return (1.0 + w * h) * E, h * E, -w * w * h * E, (1.0 - w * h) * E

    def noise_gains(self, h: float) -> tuple[float, float]:
        """(G_y, G_dy): output std of y and y' per unit std of white input noise, period h [s]."""
        c_ee, c_ed, c_de, c_dd = self.coefficients(h)
        state = [0.0, 0.0]  # y, y' at rest

        def advance(u: float, which: int) -> float:
            e = state[0] - u
            state[0], state[1] = u + c_ee * e + c_ed * state[1], c_de * e + c_dd * state[1]
            return state[which]

        g_y = noise_gain(lambda u: advance(u, 0))
        state[:] = [0.0, 0.0]
        return g_y, noise_gain(lambda u: advance(u, 1))

    def step(self, u: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
        """Filter one sample arriving h [s] after the previous; return (y, y') (new arrays)."""
        y, dy, e = self.y, self.dy, self._e
        if not self._started:
            self.y = y = np.array(u, dtype=float)
            self.dy = dy = np.zeros_like(y)
            self._started = True
            return y, dy
        if h != self._h:
            self._h, self._c = h, self.coefficients(h)
        c_ee, c_ed, c_de, c_dd = self._c
        np.subtract(y, u, out=e)  # new arrays, not in place: a caller may keep the old ones
        self.y = y = u + c_ee * e + c_ed * dy
        self.dy = dy = c_dd * dy + c_de * e
        return y, dy


def noise_gain(step: Callable[[float], float], n: int = 20000, tol: float = 1e-14) -> float:
    """√(Σ h_k²) of a causal linear filter given as a scalar step function.

    Args:
        step: ``u ↦ y`` advancing the filter by one sample (it keeps its own state, starting at
            rest); fed a unit impulse then zeros.
        n: the most samples to run.
        tol: stop once the squared response falls below ``tol`` times the running sum.

    Returns:
        The factor that maps the std of white input noise to the std of the output.
    """
    total = 0.0
    for k in range(n):
        y = step(1.0 if k == 0 else 0.0)
        total += y * y
        if k > 10 and y * y < tol * total:
            break
    return math.sqrt(total)
