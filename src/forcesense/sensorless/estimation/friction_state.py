"""Friction at standstill: a per-joint stick state and the friction band in the estimate's std.

The drive model (:mod:`forcesense.robot.drive`) gives the friction of a *sliding* joint,
τ_f(q̇) = (f_c + (f_s − f_c)·e^{−(q̇/v_s)²})·s(q̇) + f_v·q̇ with the smooth sign s = tanh(q̇/v_ε).
At standstill real friction is set-valued: anything in the static band [−f_s, f_s] (f_s the
breakaway level, = f_c without a Stribeck term), while s(0) = 0 puts it at 0, so the estimate
of τ_ext carries an error up to f_s that its ``std`` does not state. The ``friction`` option of
:class:`~forcesense.sensorless.estimation.inputs.JointTorqueInput` chooses the model:

* ``"smooth"`` (the default, unchanged): τ_f(q̇) everywhere, no friction term in the std;
* ``"band"``: ``"smooth"``'s estimate, with the band in the std: nothing known at rest,
  friction uniform on [−f_s, f_s], std_f = (1 − |s(q̇)|)·f_s/√3 (fading as the joint slides);
* ``"stick"``: a **presliding state** per joint (an elasto-plastic / play-operator model, the
  displacement form of Dahl's): the "friction left by the last motion".

**Stick state.** Per joint a play operator of half-width d_p (``presliding`` [rad], default
2e-3 rad) follows the measured position, and ρ ∈ [−1, 1] says where the joint sits in its
presliding range::

    y_k = clip(y_{k−1}, q_k − d_p, q_k + d_p)      (y_0 = q_0),      ρ_k = (q_k − y_k)/d_p

ρ = ±1 once the joint has moved d_p (from ρ = 0) or 2·d_p (after a reversal) in one direction
and stays there when it stops; ρ = 0 at the first sample and after ``reset()`` (unknown). At rest
friction is taken uniform on the interval::

    [a, b] = [max(ρ − 1, −1), min(ρ + 1, 1)]·f_s,   m_rest = (a + b)/2,   σ_rest = (b − a)/√12

so after sliding in +q̇ it is σ·[0, f_s] (mean f_s/2, std f_s/√12, half the band's): a
position-controlled joint stops while its drive still pushes in the direction of motion and
friction holds it on that side, between 0 (the push has decayed) and the breakaway level.

**Rest to sliding.** Below v_ε the joint counts as at rest (its measured velocity is noise or
creep, which the smooth sign would turn into up to 0.76·f_c of friction); from 3·v_ε on, once the
presliding has gone the way of the motion, friction is the drive model's::

    w = clip((|q̇| − v_ε)/(2·v_ε), 0, 1) · clip(ρ·sign(q̇), 0, 1)
    τ̂_f = w·τ_f(q̇) + (1 − w)·m_rest,        std_f = (1 − w)·σ_rest

The estimators subtract τ̂_f instead of τ_f(q̇) and report (``"band"`` and ``"stick"``)
std = √(std_noise² + LP(std_f)²), LP the first-order low-pass of time constant
``settle_time``/3 (1/k for the momentum observer, 2/ω for the residual): the friction error is
slow and reaches τ_ext through the estimator's own filter.

**Assumptions** (``"stick"``): the drive has stiction (real gears; the MuJoCo twin's smooth-sign
friction has none, see docs/sensorless.md); the joint is position-controlled; external loads
applied at rest that turn the friction round inside the band move the joint by less than its
presliding range and are not seen in the currents, so they fall outside the interval; the sliding
model is taken as exact (its own error is not in std_f).
"""

from __future__ import annotations

import math

import numpy as np

from forcesense._core import play_series
from forcesense._validate import FloatArray, positive
from forcesense.errors import InputError
from forcesense.robot.drive import DriveModel

__all__ = ["DEFAULT_PRESLIDING", "FRICTION_MODES", "SLIDE_FACTOR", "StandstillFriction"]

FRICTION_MODES = ("smooth", "band", "stick")
SLIDE_FACTOR = 3.0  # from |q̇| = SLIDE_FACTOR·v_ε the joint slides (s(q̇) ≥ 0.995)
DEFAULT_PRESLIDING = 2e-3  # [rad], about 7 arcmin: a gear's presliding / hysteresis range

_INV_SQRT12 = 1.0 / math.sqrt(12.0)


class StandstillFriction:
    """The friction of every joint with its std, for the ``"band"`` or ``"stick"`` model.

    One instance per estimator (it holds the stick state); see the module docstring.
    :meth:`propose` computes a sample without changing the state, :meth:`accept` commits it
    (so that a refused sample leaves the state as it was).

    Args:
        drive: the drive model (joints in the estimator's order).
        mode: ``"band"`` or ``"stick"``.
        presliding: d_p, the displacement [rad] over which friction builds up from its rest
            interval to the sliding model after the joint starts moving (``"stick"``).

    Raises:
        InputError: another mode, a non-positive ``presliding``.
    """

    def __init__(
        self, drive: DriveModel, mode: str, *, presliding: float = DEFAULT_PRESLIDING
    ) -> None:
        if mode not in FRICTION_MODES[1:]:
            raise InputError(
                f"StandstillFriction needs mode 'band' or 'stick', got {mode!r}", field="friction"
            )
        self.mode = mode
        self.drive = drive
        self.presliding = positive(presliding, "presliding", unit="rad")
        self._inv_pre = 1.0 / self.presliding
        self.gains = drive.gains
        self.coulomb, self.viscous = drive.coulomb, drive.viscous
        level = drive.coulomb if drive.stribeck is None else np.maximum(
            np.abs(drive.stribeck), np.abs(drive.coulomb))  # fmt: skip
        self.level: FloatArray = np.abs(level)
        """(nv,) the static band's half-width f_s [N·m]."""
        self.inv_eps = 1.0 / drive.v_eps
        self.v_slide = SLIDE_FACTOR * drive.v_eps
        self.v_stick = drive.v_eps
        self._inv_ramp = 1.0 / (self.v_slide - self.v_stick)
        self._band_std = self.level / math.sqrt(3.0)
        self._strib = None
        if drive.stribeck is not None and drive.v_stribeck is not None:
            self._strib = (drive.stribeck - drive.coulomb, -1.0 / drive.v_stribeck**2)
        self.reset()

    def reset(self) -> None:
        """Forget the stick state (every joint unknown: ρ = 0)."""
        self._y: FloatArray | None = None  # the play operator's state [rad]
        self._pending: tuple[FloatArray, FloatArray] | None = None
        self.rho: FloatArray = np.zeros(len(self.level))
        """(nv,) ρ = (q − y)/d_p ∈ [−1, 1] of the last accepted sample."""
        self.std: FloatArray = self._band_std.copy()
        """(nv,) std_f [N·m] of the last proposed sample."""

    def rest_interval(self, rho: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The interval [a, b] (each (nv,)) [N·m] friction at rest lies in, given ρ."""
        L = self.level
        return np.maximum(rho - 1.0, -1.0) * L, np.minimum(rho + 1.0, 1.0) * L

    def sliding(self, dq: FloatArray) -> FloatArray:
        """τ_f(q̇) (nv,) [N·m], the drive model's friction (``DriveModel.friction``)."""
        s = np.tanh(dq * self.inv_eps)
        if self._strib is None:
            return self.coulomb * s + self.viscous * dq
        level = self._strib[0] * np.exp(dq * dq * self._strib[1]) + self.coulomb
        return level * s + self.viscous * dq

    def propose(self, raw: FloatArray, q: FloatArray, dq: FloatArray) -> FloatArray:
        """τ = k·i − τ̂_f (nv,) [N·m] from currents [A], positions [rad] and velocities [rad/s].

        Sets :attr:`std` (std_f of this sample); :meth:`accept` commits the state.
        """
        if self.mode == "band":  # the smooth model's estimate, the whole band in its std
            self.std = (1.0 - np.abs(np.tanh(dq * self.inv_eps))) * self._band_std
            return self.gains * raw - self.sliding(dq)
        d = self.presliding
        y = q if self._y is None else np.minimum(np.maximum(self._y, q - d), q + d)
        tau, self.std, rho = self._stick(raw, q, dq, y)
        self._pending = (y, rho)
        return tau

    def _stick(self, raw: FloatArray, q: FloatArray, dq: FloatArray,
               y: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:  # fmt: skip
        """(τ, std_f, ρ) of the "stick" model for the play state y, elementwise (any shape)."""
        slide = self.sliding(dq)
        w = np.clip((np.abs(dq) - self.v_stick) * self._inv_ramp, 0.0, 1.0)
        rho = (q - y) * self._inv_pre
        a, b = self.rest_interval(rho)
        # sliding weight: 0 below v_ε, 1 from 3·v_ε, times how far the presliding has gone
        # in the direction of motion
        w *= np.clip(rho * np.sign(dq), 0.0, 1.0)
        rest_w = 1.0 - w
        std = rest_w * (b - a) * _INV_SQRT12
        return self.gains * raw - (w * slide + rest_w * 0.5 * (a + b)), std, rho

    def accept(self) -> None:
        """Commit the stick state of the last :meth:`propose`."""
        if self._pending is not None:
            self._y, self.rho = self._pending

    def propose_many(self, raw: FloatArray, q: FloatArray,
                     dq: FloatArray) -> tuple[FloatArray, FloatArray, tuple]:  # fmt: skip
        """:meth:`propose` then :meth:`accept` over (N, nv) samples, without changing the state.

        Returns:
            τ (N, nv) [N·m], std_f (N, nv) [N·m] of every sample, and the state after the
            last one, for :meth:`accept_many` (the play operator runs compiled where built).
        """
        if self.mode == "band":
            std = (1.0 - np.abs(np.tanh(dq * self.inv_eps))) * self._band_std
            return self.gains * raw - self.sliding(dq), std, (None, None, std[-1].copy())
        start = q[0] if self._y is None else self._y
        y = play_series(q, self.presliding, start)
        tau, std, rho = self._stick(raw, q, dq, y)
        return tau, std, (y[-1].copy(), rho[-1].copy(), std[-1].copy())

    def accept_many(self, state: tuple) -> None:
        """Keep the state :meth:`propose_many` returned."""
        y, rho, self.std = state
        if y is not None:
            self._y, self.rho = y, rho
            self._pending = (y, rho)
