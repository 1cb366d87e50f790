"""Calibrate: identify the arm's geometry from reference points and/or artefacts.

OBSERVATIONS is the observations CSV (q1_deg..q6_deg,x_mm,y_mm,z_mm) or an observation-set
JSON with any mix of reference points, fixed points (cones), distances (length bars) and
spheres. Parameters the data cannot determine are fixed at their nominal values and reported
with the reason: structural dependencies (on the paper's model theta6 and alpha6) and, without
reference points, the arm's placement on its base (d1, theta1). Data with no length at all
(cones only) is refused. The report is printed and written as JSON to --out; its "parameters"
entry is the new parameter set.

With --probe-only, --nominal is the arm's current parameter set and OBSERVATIONS one cone
(a joints CSV, or an observation set with a single fixed point): only the probe offset
(probe_x/y/z) is identified, the routine to run after changing a probe.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

HELP = "identify DH parameters (or only the probe offset) and write a calibration report"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--nominal", required=True, metavar="P.json", help="nominal parameters")
    parser.add_argument(
        "--observations",
        required=True,
        metavar="OBS",
        help="observations .csv, or an observation set .json (any mix of kinds)",
    )
    parser.add_argument("--validation", metavar="VAL", help="validation data (.csv or .json)")
    parser.add_argument("--out", required=True, metavar="R.json", help="report JSON to write")
    parser.add_argument(
        "--free",
        metavar="NAMES",
        help="comma-separated parameters to identify (default: the paper's 25: all but "
        "probe_x,probe_y)",
    )
    parser.add_argument(
        "--robust",
        choices=("off", "huber", "auto"),
        default="auto",
        help="off: plain least squares; huber: Huber IRLS with outlier rejection; auto "
        "(default): robust only when some point is beyond the rejection rule",
    )
    parser.add_argument(
        "--reference-uncertainty",
        type=float,
        metavar="MM",
        help="standard uncertainty of the reference instrument, mm (default 0.005; a CSV "
        "column uncertainty_mm states it per point)",
    )
    parser.add_argument(
        "--operator", metavar="NAME", help="who ran the calibration (kept in the report)"
    )
    parser.add_argument(
        "--model",
        metavar="MODEL",
        help="error model to identify: dh, dh+harmonics, dh+harmonics+compliance, dh+thermal "
        "... (default: the blocks of the nominal set)",
    )
    parser.add_argument(
        "--temperatures",
        metavar="C[,C...]",
        help="temperatures the observations were taken at, °C: one value for every link, or "
        "one per sensor of the nominal's thermal block",
    )
    parser.add_argument(
        "--joint-resolution",
        metavar="DEG[,DEG...]",
        help="encoder step of the joints, degrees (360 / counts per revolution; one value or "
        "six): the outlier rule allows each point the scatter its joint angles' quantization "
        "gives it",
    )
    parser.add_argument(
        "--probe-only",
        action="store_true",
        help="identify only the probe offset from one cone touched in several articulations",
    )


def _fail(message: str) -> int:
    print(f"aacmm-daemon calibrate: error: {message}", file=sys.stderr)
    return 2


def _probe_text(report: dict[str, Any]) -> str:
    def row(label: str, values: list[float], spread: list[float] | None) -> str:
        cells = "  ".join(
            f"{v:>12.6f}" + ("" if spread is None else f" ± {u:.1e}")
            for v, u in zip(values, spread or [0.0] * 3, strict=True)
        )
        return f"{label:<16}{cells}"

    before, after = report["spat"]["before"], report["spat"]["after"]
    sigma = report["residual_sigma_mm"]
    return "\n".join(
        [
            f"Probe compensation from {report['articulations']} articulations of one cone",
            row("previous probe", report["previous_probe_mm"], None),
            row("identified", report["probe_mm"], report["uncertainty_mm"]),
            row("cone (seat)", report["seat_mm"], report["seat_uncertainty_mm"]),
            f"SPAT max radial deviation: {before['max_radial_mm']:.4g} mm before, "
            f"{after['max_radial_mm']:.4g} mm after (2s {after['two_sigma_radial_mm']:.4g} mm)",
            f"residual standard deviation {'-' if sigma is None else f'{sigma:.3g}'} mm",
        ]
    )


def _temperatures(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(
            f"--temperatures: expected °C values separated by commas, got {text!r}"
        ) from None
    if not values or any(not -40.0 <= v <= 85.0 for v in values):
        raise ValueError(f"--temperatures: expected values between -40 and 85 °C, got {text!r}")
    return values


def _resolution(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(
            f"--joint-resolution: expected degrees separated by commas, got {text!r}"
        ) from None


def _report(args: argparse.Namespace) -> tuple[dict[str, Any], str]:

    from aacmm_daemon.kinematics import format_report, identify, identify_probe
    from aacmm_daemon.kinematics.thermal import at_readings
    from aacmm_daemon.observations_io import read_cone, read_observations, read_parameter_set
    from aacmm_daemon.services.traceability import traceability

    nominal = read_parameter_set(args.nominal)
    if args.probe_only:
        if args.validation is not None or args.free is not None:
            raise ValueError("--probe-only identifies probe_x/y/z only: drop --free/--validation")
        cone = read_cone(args.observations)
        report = identify_probe(nominal, cone.q_deg, uncertainty_mm=cone.uncertainty_mm).to_dict()
        return report, _probe_text(report)
    observations = read_observations(args.observations, args.reference_uncertainty)
    validation = None if args.validation is None else read_observations(args.validation)
    nominal = at_readings(nominal, _temperatures(args.temperatures))
    result = identify(
        nominal,
        observations=observations,
        free=args.free,
        validation=validation,
        robust=args.robust,
        model=args.model,
        joint_resolution_deg=_resolution(args.joint_resolution),
    )
    report = {**result.to_dict(), **traceability(operator=args.operator)}
    return report, format_report(report)


def run(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    try:
        report, text = _report(args)
        Path(args.out).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        return _fail(f"cannot write the report {exc.filename}: {exc.strerror}")
    except ValueError as exc:
        return _fail(str(exc))
    print(text)
    print(f"Report written to {args.out}")
    return 0
