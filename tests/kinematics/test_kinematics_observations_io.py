"""Observation and joint files: the CSV and observation-set JSON of docs/interfaces.md; errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aacmm_daemon.kinematics import CalibrationError
from aacmm_daemon.observations_io import (
    OBSERVATION_COLUMNS,
    ObservationFileError,
    parse_csv,
    read_cone,
    read_joints,
    read_observations,
)

HEADER = ",".join(OBSERVATION_COLUMNS)


def test_reads_columns_by_name_in_any_order() -> None:
    text = "\ufeffz_mm,q6_deg,q5_deg,q4_deg,q3_deg,q2_deg,q1_deg,y_mm,x_mm,note\n"
    text += "3,6,5,4,3,2,1,2,1,first\n\n  \n30,60,50,40,30,20,10,20,10,second\n"
    table = parse_csv(text, OBSERVATION_COLUMNS)
    assert table.tolist() == [[1, 2, 3, 4, 5, 6, 1, 2, 3], [10, 20, 30, 40, 50, 60, 10, 20, 30]]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", r"the file is empty"),
        (HEADER + "\n", r"no data lines after the header"),
        ("q1_deg,q2_deg\n1,2\n", r"line 1: the header must name .* \(missing q3_deg, q4_deg"),
        (HEADER + ",x_mm\n" + "0," * 9 + "0\n", r"line 1: .*\(repeated x_mm"),
        (HEADER + "\n" + "0," * 8 + "0\n1,abc,0,0,0,0,0,0,0\n", r"line 3, column q2_deg: 'abc'"),
        (HEADER + "\n0,0,0,0,0,0,0,0,nan\n", r"line 2, column z_mm: 'nan' is not a finite"),
        (HEADER + "\n\n0,0,0,0,0,0,0,0\n", r"line 3: expected 9 values as in the header, found 8"),
    ],
)
def test_csv_errors_name_the_line(text: str, message: str) -> None:
    with pytest.raises(ObservationFileError, match=message):
        parse_csv(text, OBSERVATION_COLUMNS, "obs.csv")


def test_files(tmp_path: Path) -> None:
    csv_file = tmp_path / "obs.csv"
    csv_file.write_text(HEADER + "\n1,2,3,4,5,6,7,8,9\n", encoding="utf-8")
    table = read_observations(csv_file).reference_points
    assert table is not None
    assert table.q_deg.tolist() == [[1, 2, 3, 4, 5, 6]] and table.xyz_mm.tolist() == [[7, 8, 9]]
    assert np.array_equal(read_joints(csv_file), table.q_deg)
    json_file = tmp_path / "obs.json"
    json_file.write_text(json.dumps({"reference_points": [{"q_deg": [1] * 6, "xyz_mm": [2] * 3}]}))
    table = read_observations(json_file).reference_points
    assert table is not None and table.xyz_mm.tolist() == [[2] * 3]
    json_file.write_text("{oops")
    with pytest.raises(ObservationFileError, match=r"obs\.json, line 1, column 2: not valid JSON"):
        read_observations(json_file)
    json_file.write_text(json.dumps({"fixed_points": [{"id": "A", "q_deg": [[0] * 6]}]}))
    with pytest.raises(
        CalibrationError, match=r"obs\.json: fixed_points\[0\]: fixed point 'A' has 1"
    ):
        read_observations(json_file)


def test_cone_files(tmp_path: Path) -> None:
    poses = [[10.0 * k, 20, 30, 40, 50, 60 + k] for k in range(4)]
    joints = tmp_path / "cone.csv"
    joints.write_text(
        ",".join(OBSERVATION_COLUMNS[:6]) + "\n" + "\n".join(",".join(map(str, q)) for q in poses)
    )
    assert read_cone(joints).q_deg.tolist() == poses
    document = tmp_path / "cone.json"
    document.write_text(
        json.dumps({"fixed_points": [{"id": "P", "q_deg": poses, "uncertainty_mm": 0.002}]})
    )
    cone = read_cone(document)
    assert cone.id == "P" and cone.uncertainty_mm == 0.002
    two = {"fixed_points": [{"id": "P", "q_deg": poses}, {"id": "Q", "q_deg": poses}]}
    document.write_text(json.dumps(two))
    with pytest.raises(ObservationFileError, match=r"exactly one fixed point .* 8 touches of 2"):
        read_cone(document)
