"""A PNG report of a monitored recording: estimates against references, errors, events, summary.

:func:`write_report` draws, from a :class:`~forcesense.recording.Recording` and the
:class:`~forcesense.sensorless.events.monitor.MonitorLog` of a
:class:`~forcesense.sensorless.events.monitor.ContactMonitor` run over it:

1. τ_ext per joint, estimated (dashed) against the reference (solid): ``tau_reference`` when
   given, else the recording's true ``tau_ext`` (simulation), else the estimate alone;
2. the error τ̂_ext − τ_ext,ref per joint;
3. the monitor's contact force (and moment, when the contact model has one) against
   ``reference`` (e.g. an F/T sensor's wrench moved to the monitored point, world axes);
4. its error;
5. the detection level max_j |τ̂_j|/θ_j with the threshold 1, the true contact spans
   (simulation) and the detected events;
6. a summary table.

Detected events are shaded on every panel from their onset to their release, labelled with
the link they were isolated on. Numbers (:func:`report_summary`, also returned by
:func:`write_report`): RMSE and largest error per joint and per wrench axis over the samples
where the estimate is valid and both signals are finite, the events with their latency (the
detector's own estimate, detection − estimated onset) and, with the recording's contact truth,
each true contact's detection delay (first detection − true start) and the false alarms.

Units: t [s], τ [N·m], force [N], moment [N·m], level [-]. Needs matplotlib (the ``viz``
extra); it draws with the Agg canvas and leaves pyplot's global state alone.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._atomic import atomic_write_bytes
from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError, MissingDependencyError, NonFiniteError, ShapeError
from forcesense.recording import Recording
from forcesense.sensorless.events.monitor import MonitorLog
from forcesense.sensorless.events.reports import CollisionEvent

__all__ = ["WRENCH_AXES", "check_log", "report_summary", "write_report"]

WRENCH_AXES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
_EVENT_COLOR = "#d62728"
_TRUTH_COLOR = "#2ca02c"
_MAX_TABLE_EVENTS = 12
_LEGEND: dict[str, Any] = {"fontsize": 7, "loc": "upper left", "bbox_to_anchor": (1.0, 1.0)}


def check_log(recording: Recording, log: MonitorLog | None) -> None:
    """Raise unless ``log`` is a :class:`MonitorLog` of ``recording`` (same samples and joints).

    Raises:
        InputError: not a Recording / MonitorLog, other time stamps or other joints (a log of
            another recording). ShapeError: another number of samples.
    """
    if not isinstance(recording, Recording):
        raise InputError(
            f"recording must be a forcesense Recording, got {type(recording).__name__}",
            field="recording",
        )
    if log is None:
        return
    if not isinstance(log, MonitorLog):
        raise InputError(
            f"log must be a MonitorLog (ContactMonitor.run(recording)), got {type(log).__name__}",
            field="log",
        )
    n, m = len(recording), len(log.estimates.t)
    if n != m:
        raise ShapeError(
            f"the log has {m} samples and the recording {n}: the log comes from another "
            "recording; run the monitor on this one",
            field="log",
        )
    if not np.array_equal(log.estimates.t, recording.t):
        k = int(np.flatnonzero(log.estimates.t != recording.t)[0])
        raise InputError(
            f"the log's time stamps differ from the recording's (sample {k}: "
            f"{log.estimates.t[k]!r} s against {recording.t[k]!r} s): the log comes from "
            "another recording; run the monitor on this one",
            field="log",
        )
    if set(log.estimates.joint_names) != set(recording.joint_names):
        raise InputError(
            f"the log is for joints {list(log.estimates.joint_names)}, the recording has "
            f"{list(recording.joint_names)}: the log comes from another robot",
            field="log",
        )


def reference_series(
    value: ArrayLike | None, name: str, n: int, widths: Sequence[int]
) -> FloatArray | None:
    """A (n, w) reference with w in ``widths``: NaN allowed (gaps), Inf refused."""
    if value is None:
        return None
    arr = as_float_array(value, name, ndim=2, finite=False)
    if arr.shape[0] != n or arr.shape[1] not in widths:
        cols = " or ".join(str(w) for w in widths)
        raise ShapeError(
            f"{name} must have shape ({n}, {cols}) (one row per sample of the recording), "
            f"got {arr.shape}",
            field=name,
        )
    if np.isinf(arr).any():
        k = tuple(int(i) for i in np.argwhere(np.isinf(arr))[0])
        raise NonFiniteError(f"{name} holds Inf at {k}; use NaN for missing samples", field=name)
    return arr


@dataclass(frozen=True)
class _Data:
    """Everything the report compares, in the log's joint order."""

    t: FloatArray
    joint_names: tuple[str, ...]
    tau_est: FloatArray
    tau_ref: FloatArray | None
    tau_ref_source: str | None
    valid: np.ndarray
    wrench: FloatArray | None
    wrench_ok: np.ndarray
    wrench_ref: FloatArray | None
    detected: np.ndarray | None
    level: FloatArray | None
    events: tuple[CollisionEvent, ...]
    contacts: tuple[tuple[str, float, float], ...]  # (link, start, end) of each true contact


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the True runs of ``mask`` (stop exclusive)."""
    m = np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist(), strict=True))


def _gather(
    recording: Recording,
    log: MonitorLog,
    reference: ArrayLike | None,
    tau_reference: ArrayLike | None,
) -> _Data:
    check_log(recording, log)
    n = len(recording)
    names = log.estimates.joint_names
    rec = recording if recording.joint_names == names else recording.reordered(names)
    tau_ref = reference_series(tau_reference, "tau_reference", n, (len(names),))
    source = "tau_reference" if tau_ref is not None else None
    if tau_ref is None and rec.tau_ext is not None:
        tau_ref, source = np.asarray(rec.tau_ext), "recording.tau_ext"
    wrench_ref = reference_series(reference, "reference", n, (3, 6))
    if wrench_ref is not None and log.wrench is None:
        raise InputError(
            "a wrench reference was given but the log has no wrench: build the ContactMonitor "
            "with a ContactWrenchEstimator (contact=...)",
            field="reference",
        )
    ok = np.ones(n, dtype=bool) if log.wrench_valid is None else np.asarray(log.wrench_valid)
    contacts = tuple(
        (c.link, float(rec.t[a]), float(rec.t[b - 1]))
        for c in rec.contacts
        for a, b in _runs(np.asarray(c.active, dtype=bool))
    )
    return _Data(
        rec.t, names, np.asarray(log.estimates.tau_ext), tau_ref, source,
        np.asarray(log.estimates.valid), None if log.wrench is None else np.asarray(log.wrench),
        ok & np.asarray(log.estimates.valid), wrench_ref, log.detected, log.level, log.events,
        tuple(sorted(contacts, key=lambda c: c[1])),
    )  # fmt: skip


def _errors(
    est: FloatArray, ref: FloatArray, mask: np.ndarray, names: Sequence[str]
) -> dict[str, Any]:
    """RMSE and largest |error| per column over ``mask`` & both finite."""
    rmse: dict[str, float | None] = {}
    peak: dict[str, float | None] = {}
    count: dict[str, int] = {}
    for j, name in enumerate(names):
        ok = mask & np.isfinite(est[:, j]) & np.isfinite(ref[:, j])
        count[name] = int(ok.sum())
        if not ok.any():
            rmse[name] = peak[name] = None
            continue
        e = est[ok, j] - ref[ok, j]
        rmse[name] = float(np.sqrt(np.mean(e * e)))
        peak[name] = float(np.max(np.abs(e)))
    return {"rmse": rmse, "max_abs_error": peak, "n_samples": count}


def _event_end(e: CollisionEvent, t_end: float) -> float:
    return t_end if e.released_at is None else float(e.released_at)


def _summarize(d: _Data, title: str, match_window: float) -> dict[str, Any]:
    out: dict[str, Any] = {
        "title": title,
        "n_samples": len(d.t),
        "duration": float(d.t[-1] - d.t[0]),
        "n_valid": int(d.valid.sum()),
    }
    tau: dict[str, Any] | None = None
    if d.tau_ref is not None:
        tau = {"reference": d.tau_ref_source, **_errors(d.tau_est, d.tau_ref, d.valid,
                                                          d.joint_names)}  # fmt: skip
    out["tau_ext"] = tau
    wrench: dict[str, Any] | None = None
    if d.wrench is not None and d.wrench_ref is not None:
        a = d.wrench_ref.shape[1]
        wrench = _errors(d.wrench[:, :a], d.wrench_ref, d.wrench_ok, WRENCH_AXES[:a])
        if d.detected is not None:
            during = _errors(d.wrench[:, :a], d.wrench_ref, d.wrench_ok & d.detected,
                             WRENCH_AXES[:a])  # fmt: skip
            wrench["rmse_detected"] = during["rmse"]
    out["wrench"] = wrench
    t_end = float(d.t[-1])
    events = []
    for e in d.events:
        loc = e.isolation.localization
        events.append({
            "index": e.index, "link": e.isolation.link, "candidates": list(e.isolation.candidates),
            "onset": float(e.onset), "detected_at": float(e.detected_at),
            "latency": float(e.latency),
            "released_at": None if e.released_at is None else float(e.released_at),
            "localized": loc is not None,
            "contact": None, "delay": None,
        })  # fmt: skip
    contacts: list[dict[str, Any]] = []
    for link, start, stop in d.contacts:
        hit = next((k for k, e in enumerate(d.events)
                    if start <= e.detected_at <= stop + match_window), None)  # fmt: skip
        delay = None if hit is None else float(d.events[hit].detected_at - start)
        contacts.append(
            {
                "link": link,
                "start": start,
                "end": stop,
                "detected": hit is not None,
                "event": None if hit is None else d.events[hit].index,
                "delay": delay,
            }
        )
        if hit is not None and events[hit]["contact"] is None:
            events[hit]["contact"], events[hit]["delay"] = link, delay
    out["events"] = events
    out["n_events"] = len(events)
    out["latencies"] = [ev["latency"] for ev in events]
    out["contacts"] = contacts
    delays: list[float] = [c["delay"] for c in contacts if c["delay"] is not None]
    out["detection_delays"] = delays
    out["n_missed"] = sum(1 for c in contacts if not c["detected"])
    # a false alarm is detected while no true contact is on (nor just ended)
    windows = [(a, b + match_window) for _, a, b in d.contacts]
    false = [e for e in d.events if not any(a <= e.detected_at <= b for a, b in windows)]
    out["n_false_alarms"] = len(false) if d.contacts else None
    out["mean_delay"] = float(np.mean(delays)) if delays else None
    out["max_delay"] = float(np.max(delays)) if delays else None
    # events still open at the end of the recording have no release
    out["open_events"] = sum(1 for e in d.events if e.released_at is None)
    out["t_end"] = t_end
    return out


def report_summary(
    recording: Recording,
    log: MonitorLog,
    *,
    reference: ArrayLike | None = None,
    tau_reference: ArrayLike | None = None,
    title: str = "",
    match_window: float = 0.1,
) -> dict[str, Any]:
    """The numbers of :func:`write_report` without drawing (same arguments).

    Returns:
        A JSON-friendly dict: ``n_samples``, ``duration`` [s], ``n_valid``; ``tau_ext`` (None
        without a reference) with ``reference`` (its source), ``rmse``, ``max_abs_error`` and
        ``n_samples`` per joint [N·m]; ``wrench`` (None without ``reference``) the same per
        axis [N, N·m], plus ``rmse_detected`` (while a collision was detected) with a
        detector; ``events`` (index, link, candidates, onset, detected_at, latency,
        released_at [s], localized, the true contact it detected and its delay [s]),
        ``n_events``, ``latencies`` [s]; with contact truth ``contacts`` (link, start, end,
        detected, event, delay), ``detection_delays``, ``n_missed``, ``n_false_alarms``,
        ``mean_delay``, ``max_delay`` [s]. Errors are None where no sample was comparable.
    """
    window = _check_window(match_window)
    if log is None:
        raise InputError("a report needs the MonitorLog of the recording", field="log")
    return _summarize(_gather(recording, log, reference, tau_reference), title, window)


def _check_window(match_window: float) -> float:
    if isinstance(match_window, bool) or not (
        isinstance(match_window, int | float) and math.isfinite(match_window) and match_window >= 0
    ):
        raise InputError(f"match_window must be a number ≥ 0 [s], got {match_window!r}",
                         field="match_window")  # fmt: skip
    return float(match_window)


# ------------------------------------------------------------------------------ drawing
def _matplotlib() -> Any:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - exercised without the extra
        raise MissingDependencyError("matplotlib", "viz") from None
    return Figure, FigureCanvasAgg


def _fmt(x: float | None, digits: int = 3) -> str:
    return "—" if x is None else f"{x:.{digits}g}"


def _shade_events(ax: Any, d: _Data, label: bool) -> None:
    t_end = float(d.t[-1])
    for e in d.events:
        ax.axvspan(e.onset, _event_end(e, t_end), color=_EVENT_COLOR, alpha=0.08, lw=0)
        ax.axvline(e.detected_at, color=_EVENT_COLOR, lw=0.8, ls=":")
        if label:
            ax.annotate(f"#{e.index} {e.isolation.link}", (e.detected_at, 1.0),
                        xycoords=("data", "axes fraction"), xytext=(2, -2),
                        textcoords="offset points", va="top", fontsize=7,
                        color=_EVENT_COLOR)  # fmt: skip


def _table_rows(s: dict[str, Any], d: _Data) -> list[list[str]]:
    rows: list[list[str]] = []
    if s["tau_ext"] is not None:
        r = s["tau_ext"]["rmse"]
        rows.append(["τ_ext RMSE [N·m]", ", ".join(f"{j}: {_fmt(r[j])}" for j in d.joint_names)])
        m = s["tau_ext"]["max_abs_error"]
        rows.append(["τ_ext max |err| [N·m]",
                     ", ".join(f"{j}: {_fmt(m[j])}" for j in d.joint_names)])  # fmt: skip
    if s["wrench"] is not None:
        r = s["wrench"]["rmse"]
        rows.append(["wrench RMSE [N, N·m]", ", ".join(f"{a}: {_fmt(v)}" for a, v in r.items())])
        if "rmse_detected" in s["wrench"]:
            r = s["wrench"]["rmse_detected"]
            rows.append(["… while detected", ", ".join(f"{a}: {_fmt(v)}" for a, v in r.items())])
    line = f"{s['n_events']}"
    if d.detected is None:
        line = "none: no collision detector in this run"
    elif s["contacts"]:
        line += (f" ({len(s['contacts'])} true contacts, {s['n_missed']} missed, "
                 f"{s['n_false_alarms']} false alarms; delay mean {_fmt(s['mean_delay'])} s, "
                 f"max {_fmt(s['max_delay'])} s)")  # fmt: skip
    rows.append(["events", line])
    for ev in s["events"][:_MAX_TABLE_EVENTS]:
        rel = "open" if ev["released_at"] is None else f"{ev['released_at']:.3f}"
        extra = "" if ev["delay"] is None else f", delay {ev['delay'] * 1e3:.1f} ms"
        loc = ", localized" if ev["localized"] else ""
        rows.append(
            [
                f"  #{ev['index']} {ev['link']}",
                f"onset {ev['onset']:.3f} s, detected {ev['detected_at']:.3f} s "
                f"(latency {ev['latency'] * 1e3:.1f} ms{extra}), released {rel}{loc}",
            ]
        )
    if len(s["events"]) > _MAX_TABLE_EVENTS:
        rows.append(["  …", f"and {len(s['events']) - _MAX_TABLE_EVENTS} more"])
    return rows


def write_report(
    path: str | os.PathLike[str],
    recording: Recording,
    log: MonitorLog,
    *,
    reference: ArrayLike | None = None,
    tau_reference: ArrayLike | None = None,
    controller: ArrayLike | None = None,
    title: str | None = None,
    width: float = 12.0,
    dpi: int = 100,
    match_window: float = 0.1,
) -> dict[str, Any]:
    """Draw the report (module docstring) into a PNG at ``path``, atomically.

    Args:
        path: the PNG file (folders are created).
        recording: the recording the monitor ran over.
        log: ``ContactMonitor.run(recording)``.
        reference: (N, 6) or (N, 3) reference wrench for the log's wrench (same point and
            axes: world axes at the monitored point) [N, N·m], NaN where missing; or None.
        tau_reference: (N, nv) reference τ_ext in the log's joint order [N·m] (e.g. a robot's
            own estimate); default the recording's true ``tau_ext`` when it has one.
        controller: (N, 3|6) the robot controller's own wrench estimate, as ``reference``.
        title: the figure title (default: the robot and the duration).
        width: figure width [in]; the height follows from the panels.
        dpi: pixels per inch; the PNG is round(width·dpi) × round(height·dpi) pixels.
        match_window: a true contact counts as detected by the first event detected between
            its start and this long after its end [s].

    Returns:
        :func:`report_summary`'s dict, plus ``path`` and ``image`` (``width``, ``height`` in
        pixels, ``panels``).

    Raises:
        InputError, ShapeError: a log of another recording, references of the wrong shape.
        MissingDependencyError: matplotlib is not installed.
    """
    if not (isinstance(width, int | float) and 2.0 <= width <= 50.0):
        raise InputError(f"width must be a number in [2, 50] in, got {width!r}", field="width")
    if isinstance(dpi, bool) or not (isinstance(dpi, int) and 20 <= dpi <= 600):
        raise InputError(f"dpi must be an integer in [20, 600], got {dpi!r}", field="dpi")
    if title is None:
        robot = recording.robot if isinstance(recording, Recording) and recording.robot else "robot"
        title = f"{robot}: external torques, contact wrench and collisions"
    window = _check_window(match_window)
    if log is None:
        raise InputError("a report needs the MonitorLog of the recording", field="log")
    d = _gather(recording, log, reference, tau_reference)
    summary = _summarize(d, title, window)
    ctrl = reference_series(controller, "controller", len(d.t), (3, 6))
    Figure, FigureCanvasAgg = _matplotlib()

    panels = ["tau"]
    if d.tau_ref is not None:
        panels.append("tau_err")
    moments = d.wrench is not None and bool(np.any(np.nan_to_num(d.wrench[:, 3:]) != 0.0))
    if d.wrench is not None:
        panels.append("force")
        if moments:
            panels.append("moment")
        if d.wrench_ref is not None:
            panels.append("wrench_err")
    if d.level is not None or d.contacts:
        panels.append("level")
    rows = _table_rows(summary, d)
    row_h, table_h = 2.2, 0.6 + 0.22 * len(rows)
    height = row_h * len(panels) + table_h + 0.6
    # matplotlib truncates inches·dpi to whole pixels: a quarter pixel more gives exactly px
    px = (round(width * dpi), round(height * dpi))
    fig = Figure(figsize=((px[0] + 0.25) / dpi, (px[1] + 0.25) / dpi), dpi=dpi,
                 layout="constrained")  # fmt: skip
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(len(panels) + 1, 1, height_ratios=[row_h] * len(panels) + [table_h])
    axes = [fig.add_subplot(grid[i, 0]) for i in range(len(panels))]
    for ax in axes[1:]:
        ax.sharex(axes[0])
    t = d.t
    for ax, kind in zip(axes, panels, strict=True):
        if kind == "tau":
            for j, name in enumerate(d.joint_names):
                if d.tau_ref is not None:
                    ax.plot(t, d.tau_ref[:, j], color=f"C{j}", lw=1.5, alpha=0.45)
                ax.plot(t, d.tau_est[:, j], color=f"C{j}", lw=0.8, ls="--", label=name)
            ref = "" if d.tau_ref_source is None else f"\n(solid {d.tau_ref_source}, dashed est.)"
            ax.set_ylabel("τ_ext [N·m]" + ref, fontsize=8)
            ax.legend(**_LEGEND)
        elif kind == "tau_err" and d.tau_ref is not None:
            for j, name in enumerate(d.joint_names):
                err = np.where(d.valid, d.tau_est[:, j] - d.tau_ref[:, j], np.nan)
                ax.plot(t, err, color=f"C{j}", lw=0.8, label=name)
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_ylabel("τ̂_ext − ref [N·m]", fontsize=8)
        elif kind in ("force", "moment") and d.wrench is not None:
            off = 0 if kind == "force" else 3
            for i in range(3):
                axis = WRENCH_AXES[off + i]
                if d.wrench_ref is not None and d.wrench_ref.shape[1] > off:
                    ax.plot(t, d.wrench_ref[:, off + i], color=f"C{i}", lw=1.5, alpha=0.45)
                if ctrl is not None and ctrl.shape[1] > off:
                    ax.plot(t, ctrl[:, off + i], color=f"C{i}", lw=0.8, ls=":")
                est = np.where(d.wrench_ok, d.wrench[:, off + i], np.nan)
                ax.plot(t, est, color=f"C{i}", lw=0.8, ls="--", label=axis)
            unit = "N" if kind == "force" else "N·m"
            ref = "" if d.wrench_ref is None else "\n(solid ref., dashed est., dotted ctrl.)"
            ax.set_ylabel(f"contact {kind} [{unit}]{ref}", fontsize=8)
            ax.legend(**_LEGEND)
        elif kind == "wrench_err" and d.wrench is not None and d.wrench_ref is not None:
            a = d.wrench_ref.shape[1]
            for i in range(a):
                err = np.where(d.wrench_ok, d.wrench[:, i] - d.wrench_ref[:, i], np.nan)
                ax.plot(t, err, color=f"C{i}", lw=0.8, ls="-" if i < 3 else ":",
                        label=WRENCH_AXES[i])  # fmt: skip
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_ylabel("wrench est. − ref\n[N, N·m]", fontsize=8)
            ax.legend(**_LEGEND)
        elif kind == "level":
            for k, (link, start, stop) in enumerate(d.contacts):
                ax.axvspan(start, stop, color=_TRUTH_COLOR, alpha=0.15, lw=0,
                           label="true contact" if k == 0 else None)  # fmt: skip
                ax.annotate(link, (start, 0.02), xycoords=("data", "axes fraction"),
                            fontsize=7, color=_TRUTH_COLOR)  # fmt: skip
            if d.level is not None:
                ax.plot(t, d.level, color="k", lw=0.8, label="level max|τ̂|/θ")
                ax.axhline(1.0, color=_EVENT_COLOR, lw=0.8, ls="--", label="threshold")
                ax.set_yscale("symlog", linthresh=1.0)
            ax.set_ylabel("detection level [-]", fontsize=8)
            ax.legend(**_LEGEND)
        _shade_events(ax, d, label=ax is axes[0])
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.25)
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel("t [s] (shaded: detected events, onset to release; dotted: detection)",
                        fontsize=8)  # fmt: skip
    tab = fig.add_subplot(grid[len(panels), 0])
    tab.axis("off")
    table = tab.table(cellText=rows, colWidths=[0.18, 0.82], loc="upper center", cellLoc="left")
    table.auto_set_font_size(False)
    table.set_fontsize(7)
    for cell in table.get_celld().values():
        cell.set_linewidth(0.3)
    fig.suptitle(title, fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    target = atomic_write_bytes(path, buf.getvalue())
    summary["path"] = str(target)
    summary["image"] = {"width": px[0], "height": px[1], "panels": panels}
    return summary
