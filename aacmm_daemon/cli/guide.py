"""Guide: the poses to capture next so a calibration's predicted workspace error drops most.

Reads the poses captured so far (q1_deg..q6_deg columns of --joints; none: start from
scratch) and prints JSON: the predicted workspace error now, and --count suggested poses in
order, each with the predicted error once it is added (I-optimal greedy design over a seeded
set of reachable candidate poses within the joint ranges). --out writes the suggested poses as
a joints CSV (q1_deg..q6_deg) to capture them in that order.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "suggest the next calibration poses (I-optimal) and the predicted workspace error"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--parameters", required=True, type=Path, metavar="P.json")
    parser.add_argument(
        "--joints", type=Path, metavar="Q.csv", help="poses captured so far (q1_deg..q6_deg)"
    )
    parser.add_argument("--count", type=int, default=10, metavar="N", help="poses to suggest")
    parser.add_argument(
        "--uncertainty",
        type=float,
        default=0.005,
        metavar="MM",
        help="reference instrument's standard uncertainty, mm (default 0.005)",
    )
    parser.add_argument("--seed", type=int, default=None, help="candidate draw seed")
    parser.add_argument("--out", type=Path, metavar="G.csv", help="write the suggested poses")


def run(args: argparse.Namespace) -> int:
    from aacmm_daemon.kinematics.guidance import CANDIDATE_SEED, suggest_poses
    from aacmm_daemon.observations_io import JOINT_COLUMNS, read_joints, read_parameter_set

    try:
        parameters = read_parameter_set(args.parameters)
        q = None if args.joints is None else read_joints(args.joints)
        found = suggest_poses(
            parameters,
            q,
            count=args.count,
            uncertainty_mm=args.uncertainty,
            seed=CANDIDATE_SEED if args.seed is None else args.seed,
        )
        if args.out is not None:
            rows = [",".join(JOINT_COLUMNS)]
            rows += [",".join(repr(float(v)) for v in pose) for pose, _ in found.suggestions]
            args.out.write_text("\n".join(rows) + "\n", encoding="utf-8")
    except OSError as exc:
        print(
            f"aacmm-daemon guide: error: cannot access {exc.filename}: {exc.strerror}",
            file=sys.stderr,
        )
        return 2
    except ValueError as exc:
        print(f"aacmm-daemon guide: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(found.to_dict(), indent=2))
    return 0
