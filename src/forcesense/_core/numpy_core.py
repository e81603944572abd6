"""The momentum observer's core in NumPy: the fallback of the compiled ``_fast`` module.

The same interface as ``forcesense._core._fast.Observer`` and the same maths (documented in
:mod:`forcesense.sensorless.estimation.observer`), with preallocated buffers and Pinocchio's
Python calls; it gives today's reference results bit for bit. It has no fast path
(:meth:`NumpyObserver.fast` always declines, so the estimator takes its Python path).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from forcesense._validate import FloatArray

__all__ = ["NumpyObserver"]


class NumpyObserver:
    """Observer state (r, p_prev, u_prev) and the per-sample step, in NumPy.

    Args:
        model: the robot's Pinocchio model.
        gravity_model: the model whose generalized gravity is subtracted (with a payload).
        gain: (nv,) K_O [1/s].
    """

    armed = False
    refresh = -1
    steps = 0
    last_r = None
    drive = False

    def __init__(self, model: pin.Model, gravity_model: pin.Model, gain: FloatArray) -> None:
        self._model, self._data = model, model.createData()
        self._model0 = pin.Model(model)  # no gravity: RNEA(q, 0, v) = M(q)·v
        self._model0.gravity = pin.Motion.Zero()
        self._data0 = self._model0.createData()
        self._gmodel, self._gdata = gravity_model, gravity_model.createData()
        self._gain = np.array(gain, dtype=float)
        self._nv = model.nv
        self._zero = np.zeros(self._nv)
        self._tiny = np.full(self._nv, 1e-300)
        self._u = np.empty(self._nv)
        self.reset()

    def reset(self) -> None:
        """Forget the state: the next sample is the first."""
        self._r = np.zeros(self._nv)
        self._p_prev = self._u_prev = self._zero
        self._h = -1.0
        self._decay = self._c_p = self._c_u = self._zero
        self._first = True

    def advance(self, h: float, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray | None:
        """One sample at interval h [s] (0 for the first): the new r, or None if not finite.

        The returned array is never modified afterwards.
        """
        C = pin.computeCoriolisMatrix(self._model, self._data, q, v)
        g = pin.computeGeneralizedGravity(self._gmodel, self._gdata, q)
        p = pin.rnea(self._model0, self._data0, q, self._zero, v)  # M(q)·v
        u = np.dot(v, C, out=self._u)  # Cᵀ·v, into the spare buffer
        u += tau
        u -= g
        r = self._r
        if h > 0.0:
            if abs(h - self._h) > 1e-9 * h:  # time-stamp jitter below 1e-9 reuses them
                self._h = h
                decay = np.exp(-self._gain * h)
                self._decay, self._c_p, self._c_u = decay, (1.0 - decay) / h, 1.0 - decay
            r = self._decay * r + self._c_p * (p - self._p_prev) - self._c_u * self._u_prev
        if not math.isfinite(r.dot(self._tiny) + u.dot(self._tiny)):
            return None
        spare = self._u_prev if self._u_prev is not self._zero else np.empty(self._nv)
        self._r, self._p_prev, self._u_prev, self._u = r, p, u, spare
        self._first = False
        return r

    def fast(self, t: float, q: object, dq: object, raw: object) -> None:
        """No fast path here: always None (the estimator takes its Python path)."""
        return None

    def update(self, sample: object) -> None:
        """No fast path here: always None (the estimator takes its Python path)."""
        return None

    def arm(self, *args: object) -> None:
        """Nothing to arm (see :meth:`fast`)."""

    def disarm(self) -> None:
        """Nothing to disarm (see :meth:`fast`)."""

    def set_drive(self, *args: object) -> None:
        """The drive's law runs in Python here (see :meth:`fast`)."""

    def run(
        self,
        t_before: float,
        t: FloatArray,
        Q: FloatArray,
        V: FloatArray,
        T: FloatArray,
        threads: int,
    ) -> FloatArray | None:
        """Samples continuing the stream, one :meth:`advance` each; None if not finite."""
        out = np.empty((len(t), self._nv))
        saved = (self._r, self._p_prev, self._u_prev.copy(), self._h, self._decay, self._c_p,
                 self._c_u, self._first)  # fmt: skip
        before = t_before
        for k, (tk, q, v, tau) in enumerate(zip(t.tolist(), Q, V, T, strict=True)):
            r = self.advance(0.0 if self._first else tk - before, q, v, tau)
            if r is None:
                (self._r, self._p_prev, self._u_prev, self._h, self._decay, self._c_p,
                 self._c_u, self._first) = saved  # fmt: skip
                return None
            out[k] = r
            before = tk
        return out
