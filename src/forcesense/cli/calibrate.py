"""``forcesense calibrate``: fit a calibration from a load set."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from forcesense.cli.common import add_json, emit, gauge_columns, names, numbers, wrench_columns
from forcesense.errors import InputError
from forcesense.ftsensor import choose_model, fit_calibration, save_calibration
from forcesense.io.table import read_table, select_columns

__all__ = ["register", "run_calibrate"]


def register(sub: Any) -> None:
    """Register the subcommand on the ``forcesense`` parser."""
    p = sub.add_parser(
        "calibrate",
        help="fit a calibration from a load set (gauge signals and known wrenches)",
        description="Fit W = K·(u − u0) (or a richer model) from LOADS.csv: one row per load, "
        "gauge columns s0, s1, ... and wrench columns Fx Fy Fz Mx My Mz [N, N·m] by default.",
    )
    p.add_argument("loads", type=Path, help="CSV with a header row")
    p.add_argument("-o", "--output", type=Path, required=True, help="calibration JSON to write")
    p.add_argument("--gauges", help="gauge columns, comma-separated (default s0, s1, ...)")
    p.add_argument("--wrench", help="wrench columns (default Fx,Fy,Fz,Mx,My,Mz; or Fx,Fy,Fz)")
    p.add_argument("--model", choices=("linear", "quadratic", "auto"), default="linear")
    p.add_argument(
        "--group",
        help="column of load-session labels for cross-validation (default: 'group' when present)",
    )
    p.add_argument("--temperature", help="temperature column; enables --temperature-term")
    p.add_argument(
        "--temperature-term",
        choices=("none", "offset", "offset+span"),
        default=None,
        help="default: offset when --temperature is given",
    )
    p.add_argument(
        "--full-scale",
        help="full scale per axis, comma-separated [N, N·m] (default: the largest load per axis)",
    )
    p.add_argument("--weighting", choices=("ols", "gls"), default="ols")
    p.add_argument("--folds", type=int, default=5, help="cross-validation folds (auto model)")
    p.add_argument(
        "--signal-unit",
        default="",
        help="unit of the gauge signals, stored as metadata (e.g. microstrain, V, counts)",
    )
    add_json(p)
    p.set_defaults(handler=run_calibrate)


def run_calibrate(args: argparse.Namespace) -> int:
    """``forcesense calibrate``."""
    table = read_table(args.loads)
    cols = list(table)
    gauges = names(args.gauges, "--gauges") or gauge_columns(cols)
    if not gauges:
        raise InputError(
            f"{args.loads}: no gauge columns s0, s1, ... found (columns: {', '.join(cols)}); "
            "name them with --gauges",
            field="--gauges",
        )
    wcols = names(args.wrench, "--wrench") or wrench_columns(cols)
    signals = select_columns(table, gauges, "gauge", str(args.loads))
    wrenches = select_columns(table, wcols, "wrench", str(args.loads))
    group_col = args.group or ("group" if "group" in table else None)
    groups = (
        select_columns(table, [group_col], "group", str(args.loads))[:, 0] if group_col else None
    )
    temperature = None
    term = args.temperature_term or "none"
    if args.temperature:
        temperature = select_columns(table, [args.temperature], "temperature", str(args.loads))[
            :, 0
        ]
        term = args.temperature_term or "offset"
    full_scale = numbers(args.full_scale, "--full-scale", len(wcols))
    options: dict[str, Any] = {
        "temperature": temperature,
        "temperature_term": term,
        "axis_names": wcols,
        "gauge_names": gauges,
    }
    model = args.model
    cv_payload: list[dict[str, Any]] = []
    cv_text = ""
    if model == "auto":
        candidates = [("linear", term), ("quadratic", term)]
        cv_options = {k: v for k, v in options.items() if k != "temperature_term"}
        (model, _), results = choose_model(
            signals,
            wrenches,
            candidates=candidates,
            groups=groups,
            n_splits=args.folds,
            full_scale=full_scale,
            weighting=args.weighting,
            **cv_options,
        )
        cv_payload = [
            {"model": r.model, "score_pct_fs": r.score, "errors": r.report.to_dict()}
            for r in results
        ]
        cv_text = (
            "cross-validation (held-out groups), mean RMSE in % FS:\n"
            + "\n".join(f"  {r.model:<10} {r.score:.4f}" for r in results)
            + f"\nchosen: {model}\n\n"
        )
    metadata = {"source": str(args.loads), "signal_unit": args.signal_unit, "n_loads": len(signals)}
    result = fit_calibration(
        signals,
        wrenches,
        model=model,
        full_scale=full_scale,
        weighting=args.weighting,
        groups=groups,
        metadata=metadata,
        **options,
    )
    save_calibration(result.calibration, args.output)
    payload = {
        "output": str(args.output),
        "model": model,
        "temperature_term": term,
        "n_loads": len(signals),
        "n_gauges": len(gauges),
        "condition_number": result.condition_number,
        "errors": result.report.to_dict(),
        "cross_validation": cv_payload,
    }
    text = (
        f"{len(signals)} loads, {len(gauges)} gauges, model {model}"
        f"{'' if term == 'none' else ' + temperature ' + term}, load-set condition number "
        f"{result.condition_number:.3g}\n\n{cv_text}fit residuals:\n{result.report.table()}\n\n"
        f"wrote {args.output}"
    )
    emit(args, payload, text)
    return 0
