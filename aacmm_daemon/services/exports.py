"""Session points as the file formats other tools read, and recomputed with another geometry.

The observations CSV is the calibration input of docs/interfaces.md: joint angles and the reference
instrument's coordinates. A point without a reference says nothing about the arm's error, so it
is left out of the CSV (and out of calibrations); the PLY holds every measured point.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from aacmm_daemon.kinematics import ParameterSet, probe_points
from aacmm_daemon.store import StoredPoint

CSV_HEADER = "q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,x_mm,y_mm,z_mm"


def joint_angles(points: Sequence[StoredPoint]) -> np.ndarray:
    """(N, 6) degrees, (0, 6) for no points: the stored angles are what every recomputation
    starts from, since the stored coordinates belong to the set active at capture."""
    return np.array([p.q_deg for p in points], dtype=float).reshape(-1, 6)


def reference_observations(points: Sequence[StoredPoint]) -> tuple[np.ndarray, np.ndarray]:
    """(N, 6) joint angles in degrees and (N, 3) reference points in mm, for referenced points."""
    referenced = [p for p in points if p.reference_mm is not None]
    q = joint_angles(referenced)
    reference = np.array([p.reference_mm for p in referenced], dtype=float).reshape(-1, 3)
    return q, reference


def observations_csv(points: Sequence[StoredPoint]) -> str:
    """The observations CSV; `repr` of a float round-trips exactly."""
    lines = [CSV_HEADER]
    for point in points:
        if point.reference_mm is not None:
            lines.append(",".join(repr(float(v)) for v in (*point.q_deg, *point.reference_mm)))
    return "\n".join(lines) + "\n"


def points_ply(points: Sequence[StoredPoint], comment: str) -> str:
    """ASCII PLY of the measured points (mm), one vertex per point, with the point id."""
    header = [
        "ply",
        "format ascii 1.0",
        *(f"comment {line}" for line in comment.splitlines()),
        f"element vertex {len(points)}",
        "property double x",
        "property double y",
        "property double z",
        "property int point_id",
        "end_header",
    ]
    rows = [f"{p.x_mm!r} {p.y_mm!r} {p.z_mm!r} {p.id}" for p in points]
    return "\n".join([*header, *rows]) + "\n"


def recompute(
    points: Sequence[StoredPoint], parameter_set_id: int, parameters: ParameterSet
) -> list[StoredPoint]:
    """The points as another parameter set would have measured them, from the stored angles."""
    if not points:
        return []
    xyz = probe_points(parameters, joint_angles(points))
    return [
        dataclasses.replace(
            point,
            x_mm=float(x),
            y_mm=float(y),
            z_mm=float(z),
            parameter_set_id=parameter_set_id,
        )
        for point, (x, y, z) in zip(points, xyz.tolist(), strict=True)
    ]
