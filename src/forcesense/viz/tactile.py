"""A PNG of a tactile array's frames and the contacts found in them, with a slip timeline.

:func:`write_tactile_png` draws, for a few chosen frames of a grid array, the pressure image
(kPa, one colour scale for all panels), the outline of every detected contact's taxels, its
centroid (a cross) and the frame's centre of pressure (a dot), with the true contact point
when given (a ring); below them, over the whole stream, the total normal force and, when slip
states are given, the slip detector's state against the true slip. Units: pressures [Pa]
(drawn in kPa), positions [m] in the array's frame (drawn in mm), time [s]. Needs matplotlib
(the ``viz`` extra); it draws with the Agg canvas and leaves pyplot's global state alone. The
file is written atomically.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._atomic import atomic_write_bytes
from forcesense.errors import InputError, MissingDependencyError

__all__ = ["write_tactile_png"]


def _matplotlib() -> Any:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - exercised without the extra
        raise MissingDependencyError("matplotlib", "viz") from None
    return Figure, FigureCanvasAgg


def write_tactile_png(
    path: str | os.PathLike[str],
    array: Any,
    results: Sequence[Any],
    *,
    panels: Sequence[int] | None = None,
    states: Sequence[Any] | None = None,
    true_slip: ArrayLike | None = None,
    true_points: ArrayLike | None = None,
    title: str | None = None,
    dpi: int = 110,
) -> Path:
    """Draw frames, their contacts and the slip timeline into a PNG at ``path``.

    Args:
        path: the PNG (its folder is created).
        array: the :class:`~forcesense.tactile.array.TaxelArray` (a regular grid).
        results: one :class:`~forcesense.tactile.array.FrameResult` per frame, with ``t``.
        panels: indices of the frames to draw (default: four spread over the stream).
        states: one :class:`~forcesense.tactile.slip.SlipState` per frame, or None.
        true_slip: (N,) the true slip per frame, or None.
        true_points: (N, 3) true contact points [m] in the array's frame, or None.
        title: the figure's title.
        dpi: resolution [dots per inch].

    Returns:
        The path written.

    Raises:
        InputError: no frames, an array that is not a grid, panels out of range, lengths
            that differ. MissingDependencyError: no matplotlib.
    """
    Figure, FigureCanvasAgg = _matplotlib()
    n = len(results)
    if n == 0:
        raise InputError("no frames to draw", field="results")
    if getattr(array, "shape", None) is None:
        raise InputError("write_tactile_png draws grid arrays (TaxelArray.grid)", field="array")
    rows, cols = array.shape
    slip_true = None if true_slip is None else np.asarray(true_slip, dtype=float).reshape(-1)
    pts = None if true_points is None else np.asarray(true_points, dtype=float)
    if pts is not None and pts.shape != (n, 3):
        raise InputError(f"true_points must have shape ({n}, 3) [m] (NaN without contact), "
                         f"got {pts.shape}", field="true_points")  # fmt: skip
    for name, seq in (("states", states), ("true_slip", slip_true)):
        if seq is not None and len(seq) != n:
            raise InputError(f"{name} has {len(seq)} entries for {n} frames", field=name)
    picks = list(panels) if panels is not None else [int(i) for i in np.linspace(0, n - 1, 4)]
    if not picks or any(not (0 <= i < n) for i in picks):
        raise InputError(f"panels must be frame indices in [0, {n}), got {picks}", field="panels")
    t = np.array([np.nan if r.t is None else r.t for r in results], dtype=float)
    pos = np.asarray(array.positions)
    x_mm = pos[:, 0].reshape(rows, cols) * 1e3
    y_mm = pos[:, 1].reshape(rows, cols) * 1e3
    half = 0.5 * float(array.pitch) * 1e3
    extent = (x_mm.min() - half, x_mm.max() + half, y_mm.min() - half, y_mm.max() + half)
    vmax = max(float(np.max(results[i].pressure)) for i in picks) / 1e3 or 1.0

    fig = Figure(figsize=(3.0 * len(picks) + 0.8, 6.4))
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, len(picks), height_ratios=(1.25, 1.0), hspace=0.35)
    image = None
    for j, i in enumerate(picks):
        ax = fig.add_subplot(grid[0, j])
        r = results[i]
        img = np.asarray(r.pressure).reshape(rows, cols) / 1e3
        image = ax.imshow(img, origin="lower", extent=extent, cmap="viridis", vmin=0.0,
                          vmax=vmax, interpolation="nearest")  # fmt: skip
        for c in r.contacts:
            mask = np.zeros(rows * cols)
            mask[np.asarray(c.taxels)] = 1.0
            ax.contour(x_mm, y_mm, mask.reshape(rows, cols), levels=[0.5], colors="white",
                       linewidths=0.8)  # fmt: skip
            ax.plot(c.centroid[0] * 1e3, c.centroid[1] * 1e3, "w+", ms=9, mew=1.5)
        if np.all(np.isfinite(r.cop)):
            ax.plot(r.cop[0] * 1e3, r.cop[1] * 1e3, "o", color="#d62728", ms=4)
        if pts is not None and np.all(np.isfinite(pts[i])):
            ax.plot(pts[i, 0] * 1e3, pts[i, 1] * 1e3, "o", mfc="none", mec="#ff7f0e", ms=9)
        slip_txt = ""
        if states is not None:
            slip_txt = ", slip" if states[i].slip else (", incipient" if states[i].incipient
                                                        else "")  # fmt: skip
        ax.set_title(f"t = {t[i]:.3f} s: {r.total_force:.2f} N, {r.n_contacts} contact"
                     f"{'' if r.n_contacts == 1 else 's'}{slip_txt}", fontsize=8)  # fmt: skip
        ax.set_xlabel("x [mm]", fontsize=8)
        if j == 0:
            ax.set_ylabel("y [mm]", fontsize=8)
        ax.tick_params(labelsize=7)
    if image is not None:
        cbar = fig.colorbar(image, ax=fig.axes, fraction=0.02, pad=0.01)
        cbar.set_label("pressure [kPa]", fontsize=8)

    ax_f = fig.add_subplot(grid[1, :])
    ax_f.plot(t, [r.total_force for r in results], color="#1f77b4", lw=1.2,
              label="total normal force [N]")  # fmt: skip
    for i in picks:
        ax_f.axvline(t[i], color="grey", lw=0.6, ls=":")
    ax_f.set_xlabel("t [s]", fontsize=8)
    ax_f.set_ylabel("force [N]", fontsize=8)
    ax_f.tick_params(labelsize=7)
    if states is not None or slip_true is not None:
        ax_s = ax_f.twinx()
        if slip_true is not None:
            ax_s.fill_between(t, 0, slip_true, step="post",
                              color="#ff7f0e", alpha=0.25, label="true slip")  # fmt: skip
        if states is not None:
            ax_s.step(t, [float(s.slip) for s in states], where="post", color="#d62728", lw=1.2,
                      label="detected slip")  # fmt: skip
            ax_s.plot(t, [s.confidence for s in states], color="#9467bd", lw=0.8,
                      label="confidence")  # fmt: skip
        ax_s.set_ylim(-0.05, 1.15)
        ax_s.set_ylabel("slip / confidence", fontsize=8)
        ax_s.tick_params(labelsize=7)
        ax_s.legend(loc="upper left", fontsize=7)
    ax_f.legend(loc="lower right", fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return atomic_write_bytes(path, buf.getvalue())
