"""Session points as the file formats other tools read, and recomputed with another geometry.

Every export is a generator of text chunks (a header, then blocks of rows), so a route can
send it as it is made. The formats:

- measured CSV (`x_mm,y_mm,z_mm,i,j,k,q1_deg..q6_deg`): every measured point, its probe
  direction and its joint angles;
- observations CSV: the calibration input of docs/interfaces.md, joint angles and the reference
  instrument's coordinates. A point without a reference says nothing about the arm's error, so
  it is left out (and out of calibrations);
- joints CSV (`q1_deg..q6_deg`): every point's joint angles, what `aacmm-daemon verify` reads;
- ASC: `X Y Z I J K` per line, the point cloud format inspection and reverse-engineering
  programs import;
- PLY: every measured point with its id and its direction as the vertex normal.

Points stored before the daemon recorded the probe direction get theirs computed from their
joint angles with the parameter set that measured them (`with_directions`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from aacmm_daemon.kinematics import ParameterSet, probe_points
from aacmm_daemon.kinematics.probe_axis import AxisModel
from aacmm_daemon.store import StoredPoint

JOINT_COLUMNS = "q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg"
CSV_HEADER = f"{JOINT_COLUMNS},x_mm,y_mm,z_mm"
MEASURED_HEADER = f"x_mm,y_mm,z_mm,i,j,k,{JOINT_COLUMNS}"
ROWS_PER_CHUNK = 1000

Chunks = Iterator[str]


def _chunked(header: str | None, rows: Iterator[str]) -> Chunks:
    if header is not None:
        yield header + "\n"
    block: list[str] = []
    for row in rows:
        block.append(row)
        if len(block) == ROWS_PER_CHUNK:
            yield "\n".join(block) + "\n"
            block = []
    if block:
        yield "\n".join(block) + "\n"


def _ijk(point: StoredPoint) -> tuple[float, ...]:
    return point.ijk if point.ijk is not None else (0.0, 0.0, 0.0)


def with_directions(
    points: Sequence[StoredPoint], parameters: Callable[[int], ParameterSet]
) -> list[StoredPoint]:
    """The points, those without `ijk` given the one their parameter set computes."""
    models: dict[int, AxisModel] = {}
    result = []
    for point in points:
        if point.ijk is None:
            model = models.get(point.parameter_set_id)
            if model is None:
                model = models[point.parameter_set_id] = AxisModel(
                    parameters(point.parameter_set_id)
                )
            point = dataclasses.replace(point, ijk=model.ijk_deg(point.q_deg))
        result.append(point)
    return result


def measured_csv(points: Sequence[StoredPoint]) -> Chunks:
    """Full precision (`repr` of a float round-trips exactly)."""
    rows = (
        ",".join(repr(float(v)) for v in (p.x_mm, p.y_mm, p.z_mm, *_ijk(p), *p.q_deg))
        for p in points
    )
    return _chunked(MEASURED_HEADER, rows)


def joints_csv(points: Sequence[StoredPoint]) -> Chunks:
    return _chunked(JOINT_COLUMNS, (",".join(repr(float(v)) for v in p.q_deg) for p in points))


def points_asc(points: Sequence[StoredPoint]) -> Chunks:
    """No header: X Y Z in mm and the unit direction I J K, space separated."""
    rows = (" ".join(f"{v:.6f}" for v in (p.x_mm, p.y_mm, p.z_mm, *_ijk(p))) for p in points)
    return _chunked(None, rows)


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


def observations_csv(points: Sequence[StoredPoint]) -> Chunks:
    """The observations CSV; `repr` of a float round-trips exactly."""
    rows = (
        ",".join(repr(float(v)) for v in (*p.q_deg, *p.reference_mm))
        for p in points
        if p.reference_mm is not None
    )
    return _chunked(CSV_HEADER, rows)


def points_ply(points: Sequence[StoredPoint], comment: str) -> Chunks:
    """ASCII PLY of the measured points (mm), one vertex per point, with the point id and the
    probe direction as the normal (nx, ny, nz)."""
    header = [
        "ply",
        "format ascii 1.0",
        *(f"comment {line}" for line in comment.splitlines()),
        f"element vertex {len(points)}",
        "property double x",
        "property double y",
        "property double z",
        "property int point_id",
        "property double nx",
        "property double ny",
        "property double nz",
        "end_header",
    ]
    rows = (
        f"{p.x_mm!r} {p.y_mm!r} {p.z_mm!r} {p.id} " + " ".join(repr(float(v)) for v in _ijk(p))
        for p in points
    )
    return _chunked("\n".join(header), rows)


def recompute(
    points: Sequence[StoredPoint], parameter_set_id: int, parameters: ParameterSet
) -> list[StoredPoint]:
    """The points as another parameter set would have measured them, from the stored angles."""
    if not points:
        return []
    q = joint_angles(points)
    xyz = probe_points(parameters, q)
    ijk = AxisModel(parameters).ijk_rad(np.radians(q))
    return [
        dataclasses.replace(
            point,
            x_mm=float(x),
            y_mm=float(y),
            z_mm=float(z),
            ijk=tuple(n),
            parameter_set_id=parameter_set_id,
        )
        for point, (x, y, z), n in zip(points, xyz.tolist(), ijk.tolist(), strict=True)
    ]
