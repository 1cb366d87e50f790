"""Verification tests (ASME B89.4.22, ISO 10360-12) on joint angles recorded on artefacts.

Each test computes the probe points of the joint-angle rows of a CSV file (header
q1_deg..q6_deg; other columns such as x_mm,y_mm,z_mm are ignored) with the given parameter set
and prints the figures as JSON (mm):

  spat        poses that all seat the probe in one cone: half_range_mm {x,y,z} ((max-min)/2),
              two_sigma_mm {x,y,z} (2 x sample std), max_radial_mm (largest distance from the
              mean point), two_sigma_radial_mm (ASME 2s_SPAT), max_span_mm
  sphere      25 (or more) probe-ball centres on a calibrated sphere: p_size_mm (measured minus
              calibrated diameter, the measured one being 2 x fitted radius - ball diameter),
              p_form_mm (radial range)
  location    one CSV per articulation, each touching the same sphere points (ISO L_Dia.5x5:Art):
              l_dia_mm (diameter of the smallest sphere holding every fitted centre); each
              fit's radius is free, as in the standard and the API, unless --hold-radius
              (the output's "radius" says which)
  length      E_Uni: row i of --joints and row i of --joints-b are the two ends of bar placement i
  volumetric  the ASME volumetric test: as length, named as in ASME B89.4.22

Every test takes --mpe MM (the arm's maximum permissible error for its decision figure; the
JSON then carries "pass", "mpe_mm" and "checks"). spat and sphere take several --joints files,
one per position, and keep the worst; --procedure NAME (spat, sphere, location) checks the
files against a standard's plan (asme-b89.4.22-spat, iso10360-12-probing, iso10360-12-l-dia)
and says what is missing. spat also prints range_mm {x,y,z} (max - min) and two_delta_max_mm.

Errors print one line on stderr and exit with status 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

HELP = "verification tests (SPAT, sphere P_Size/P_Form, L_Dia, E_Uni) on recorded joint angles"


def _common(parser: argparse.ArgumentParser, procedure: str | None = None) -> None:
    parser.add_argument(
        "--parameters",
        required=True,
        type=Path,
        metavar="P.json",
        help="parameter set JSON used to compute the probe points",
    )
    parser.add_argument(
        "--mpe",
        type=float,
        metavar="MM",
        help="maximum permissible error of the decision figure, mm: adds pass/fail",
    )
    if procedure is not None:
        parser.add_argument(
            "--procedure",
            choices=[procedure],
            help="check the files against this standard's plan (positions, points each)",
        )


def _positions(parser: argparse.ArgumentParser, help_text: str) -> None:
    parser.add_argument(
        "--joints", required=True, type=Path, nargs="+", metavar="Q.csv", help=help_text
    )


def _joints(parser: argparse.ArgumentParser, help_text: str) -> None:
    parser.add_argument("--joints", required=True, type=Path, metavar="Q.csv", help=help_text)


def _sphere_sizes(parser: argparse.ArgumentParser, required: bool) -> None:
    parser.add_argument(
        "--diameter",
        type=float,
        required=required,
        metavar="MM",
        help="calibrated diameter of the test sphere, mm",
    )
    parser.add_argument(
        "--ball-diameter",
        type=float,
        required=required,
        metavar="MM",
        help="probe ball diameter the arm's software assumes, mm (0: point probe)",
    )


def _lengths(parser: argparse.ArgumentParser) -> None:
    _common(parser)
    _joints(parser, "first end of every bar placement, one row per placement")
    parser.add_argument(
        "--joints-b",
        required=True,
        type=Path,
        metavar="B.csv",
        help="second end of every bar placement, same row order as --joints",
    )
    parser.add_argument(
        "--length", required=True, type=float, metavar="MM", help="calibrated length of the bar, mm"
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    tests = parser.add_subparsers(dest="test", metavar="TEST", required=True)
    spat = tests.add_parser("spat", help="single-point articulation test (ASME B89.4.22)")
    _common(spat, "asme-b89.4.22-spat")
    _positions(spat, "poses that all seat the probe in one cone; one file per cone position")
    sphere = tests.add_parser("sphere", help="sphere test: P_Size, P_Form (ISO 10360-12)")
    _common(sphere, "iso10360-12-probing")
    _positions(sphere, "poses touching the sphere (at least 25); one file per position")
    _sphere_sizes(sphere, required=True)
    location = tests.add_parser("location", help="articulated location L_Dia (ISO 10360-12)")
    _common(location, "iso10360-12-l-dia")
    _positions(location, "one file per articulation (the standard: 5 files of 5 poses)")
    location.add_argument(
        "--hold-radius",
        action="store_true",
        help="hold every fit at (--diameter + --ball-diameter)/2 instead of fitting the radius",
    )
    _sphere_sizes(location, required=False)
    location.epilog = (
        "By default each fit's radius is free, as in ISO 10360-12 and in POST "
        "/v1/verifications; --hold-radius (the API's hold_radius) holds it, which needs "
        "--diameter and --ball-diameter."
    )
    length = tests.add_parser("length", help="length test E_Uni (ISO 10360-12)")
    _lengths(length)
    volumetric = tests.add_parser("volumetric", help="volumetric test (ASME B89.4.22)")
    _lengths(volumetric)


def _judged(args: argparse.Namespace) -> dict[str, Any]:
    from aacmm_daemon.observations_io import read_joints
    from aacmm_daemon.verification.procedures import judge, plan_named, plan_status

    figures = _figures(args)
    status = None
    if getattr(args, "procedure", None):
        plan = plan_named(args.procedure, args.test)
        status = plan_status(plan, [len(read_joints(path)) for path in args.joints])
    return {**figures, **judge(figures, args.mpe, status)}


def _figures(args: argparse.Namespace) -> dict[str, Any]:
    from aacmm_daemon import verification
    from aacmm_daemon.kinematics import probe_points
    from aacmm_daemon.observations_io import read_joints, read_parameter_set
    from aacmm_daemon.verification.procedures import worst

    parameters = read_parameter_set(args.parameters)

    def points(path: Path) -> Any:
        return probe_points(parameters, read_joints(path))

    if args.test in ("spat", "sphere"):

        def one(path: Path) -> dict[str, Any]:
            if args.test == "spat":
                return verification.spat(points(path)).to_dict()
            return verification.sphere_test(
                points(path), diameter_mm=args.diameter, ball_diameter_mm=args.ball_diameter
            ).to_dict()

        figures = worst([one(path) for path in args.joints])
        if len(args.joints) == 1:
            figures.pop("positions")
        return figures
    if args.test == "location":
        if (args.diameter is None) != (args.ball_diameter is None):
            raise ValueError("give both --diameter and --ball-diameter, or neither")
        if args.hold_radius and args.diameter is None:
            raise ValueError("--hold-radius needs --diameter and --ball-diameter")
        radius = None
        if args.hold_radius:
            radius = (args.diameter + args.ball_diameter) / 2.0
        sets = [points(path) for path in args.joints]
        return verification.articulated_location(sets, center_radius_mm=radius).to_dict()
    test = verification.length_test if args.test == "length" else verification.volumetric_test
    return test(points(args.joints), points(args.joints_b), args.length).to_dict()


def run(args: argparse.Namespace) -> int:
    import json
    import sys

    try:
        figures = _judged(args)
    except (OSError, ValueError) as exc:
        message = " ".join(str(exc).split())
        print(f"aacmm-daemon verify {args.test}: error: {message}", file=sys.stderr)
        return 2
    print(json.dumps(figures, indent=2))
    return 0
