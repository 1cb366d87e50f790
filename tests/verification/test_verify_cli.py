"""`aacmm-daemon verify ...` through the real dispatcher, with files in tmp_path."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from aacmm_daemon.cli import main
from aacmm_daemon.emulator import scenarios
from aacmm_daemon.kinematics import ParameterSet, paper_truth

HEADER = "q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,x_mm,y_mm,z_mm"


def write_joints(path: Path, q_deg: np.ndarray) -> Path:
    rows = [",".join(repr(float(v)) for v in row) + ",0,0,0" for row in q_deg]
    path.write_text("\n".join([HEADER, *rows]) + "\n")
    return path


def write_parameters(path: Path, parameters: ParameterSet) -> Path:
    path.write_text(json.dumps(parameters.to_dict()))
    return path


@pytest.fixture
def truth_file(tmp_path: Path) -> Path:
    return write_parameters(tmp_path / "truth.json", paper_truth())


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, dict, str]:
    code = main(["verify", *argv])
    captured = capsys.readouterr()
    return code, (json.loads(captured.out) if code == 0 else {}), captured.err


def test_spat_exact_and_nominal(tmp_path: Path, truth_file: Path, capsys) -> None:
    cone = scenarios.spat_layout(paper_truth(), np.random.default_rng(0), count=12)
    joints = write_joints(tmp_path / "q.csv", cone.fixed_points[0].q_deg)
    code, figures, _ = run(
        ["spat", "--parameters", str(truth_file), "--joints", str(joints)], capsys
    )
    assert code == 0
    assert set(figures["half_range_mm"]) == set(figures["two_sigma_mm"]) == {"x", "y", "z"}
    assert figures["max_radial_mm"] < 1e-9
    nominal = write_parameters(tmp_path / "nominal.json", ParameterSet.nominal())
    code, figures, _ = run(["spat", "--parameters", str(nominal), "--joints", str(joints)], capsys)
    assert code == 0 and figures["max_radial_mm"] > 0.5


def test_sphere(tmp_path: Path, truth_file: Path, capsys) -> None:
    layout = scenarios.sphere_layout(paper_truth(), np.random.default_rng(1))
    joints = write_joints(tmp_path / "s.csv", layout.spheres[0].q_deg)
    code, figures, _ = run(
        [
            "sphere",
            "--parameters",
            str(truth_file),
            "--joints",
            str(joints),
            "--diameter",
            "25.4",
            "--ball-diameter",
            "6",
        ],
        capsys,
    )
    assert code == 0
    assert abs(figures["p_size_mm"]) < 1e-9 and figures["p_form_mm"] < 1e-9


def test_location(tmp_path: Path, truth_file: Path, capsys) -> None:
    layout = scenarios.location_layout(paper_truth(), np.random.default_rng(2))
    files = [
        str(write_joints(tmp_path / f"a{i}.csv", s.q_deg)) for i, s in enumerate(layout.spheres)
    ]
    code, figures, _ = run(
        [
            "location",
            "--parameters",
            str(truth_file),
            "--joints",
            *files,
            "--hold-radius",
            "--diameter",
            "25.4",
            "--ball-diameter",
            "6",
        ],
        capsys,
    )
    assert code == 0 and figures["count"] == 5 and figures["l_dia_mm"] < 1e-9
    assert figures["center_radius_mm"] == pytest.approx(15.7) and figures["radius"] == "held"


@pytest.mark.parametrize("test", ["length", "volumetric"])
def test_length(tmp_path: Path, truth_file: Path, capsys, test: str) -> None:
    layout = scenarios.length_layout(
        paper_truth(), np.random.default_rng(3), centers_mm=[(700.0, 0.0, 200.0)]
    )
    a = write_joints(tmp_path / "a.csv", np.vstack([b.start.q_deg for b in layout.bars]))
    b = write_joints(tmp_path / "b.csv", np.vstack([b.end.q_deg for b in layout.bars]))
    code, figures, _ = run(
        [
            test,
            "--parameters",
            str(truth_file),
            "--joints",
            str(a),
            "--joints-b",
            str(b),
            "--length",
            "600",
        ],
        capsys,
    )
    assert code == 0 and figures["count"] == 7 and figures["max_abs_error_mm"] < 1e-9
    assert figures["test"] == ("e_uni" if test == "length" else "volumetric")


def test_extra_and_reordered_columns_are_ignored(tmp_path: Path, truth_file: Path, capsys):
    q = scenarios.spat_layout(paper_truth(), np.random.default_rng(4), count=5).poses()
    lines = ["note,q6_deg,q5_deg,q4_deg,q3_deg,q2_deg,q1_deg"]
    lines += ["hello," + ",".join(repr(float(v)) for v in row[::-1]) for row in q]
    joints = tmp_path / "q.csv"
    joints.write_text("\n".join(lines) + "\n\n")
    code, figures, _ = run(
        ["spat", "--parameters", str(truth_file), "--joints", str(joints)], capsys
    )
    assert code == 0 and figures["count"] == 5 and figures["max_radial_mm"] < 1e-9


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("q1_deg,q2_deg\n1,2\n", "missing q3_deg"),
        (HEADER + "\n1,2,3,4,5,x,0,0,0\n", "line 2, column q6_deg: 'x' is not a number"),
        (HEADER + "\n", "no data lines after the header"),
        (HEADER + "\n1,2,3,4,5,6,0,0,0\n2,3,4,5,6,7,0,0,0\n", "at least 3 points"),
    ],
)
def test_errors_are_one_line_and_exit_2(
    tmp_path: Path, truth_file: Path, capsys, content: str, message: str
) -> None:
    joints = tmp_path / "q.csv"
    joints.write_text(content)
    code, _, err = run(["spat", "--parameters", str(truth_file), "--joints", str(joints)], capsys)
    assert code == 2
    assert message in err and err.count("\n") == 1 and err.startswith("aacmm-daemon verify")


def test_missing_files_and_bad_parameters(tmp_path: Path, truth_file: Path, capsys) -> None:
    code, _, err = run(
        ["spat", "--parameters", str(truth_file), "--joints", str(tmp_path / "none.csv")], capsys
    )
    assert code == 2 and "No such file" in err
    bad = tmp_path / "bad.json"
    bad.write_text('{"model": "dh"}')
    joints = write_joints(tmp_path / "q.csv", np.zeros((3, 6)))
    code, _, err = run(["spat", "--parameters", str(bad), "--joints", str(joints)], capsys)
    assert code == 2 and "joints" in err and err.count("\n") == 1


def test_location_needs_both_sizes(tmp_path: Path, truth_file: Path, capsys) -> None:
    joints = write_joints(tmp_path / "q.csv", np.zeros((5, 6)))
    code, _, err = run(
        [
            "location",
            "--parameters",
            str(truth_file),
            "--joints",
            str(joints),
            str(joints),
            "--diameter",
            "25.4",
        ],
        capsys,
    )
    assert code == 2 and "both --diameter and --ball-diameter" in err


def test_spat_with_mpe_and_the_asme_plan(tmp_path: Path, capsys) -> None:
    nominal = write_parameters(tmp_path / "nominal.json", ParameterSet.nominal())
    files = []
    for k in range(2):
        cone = scenarios.spat_layout(paper_truth(), np.random.default_rng(10 + k), count=10)
        files.append(str(write_joints(tmp_path / f"q{k}.csv", cone.fixed_points[0].q_deg)))
    argv = ["spat", "--parameters", str(nominal), "--joints", *files, "--mpe", "0.05"]
    code, figures, _ = run([*argv, "--procedure", "asme-b89.4.22-spat"], capsys)
    assert code == 0 and figures["pass"] is False and figures["mpe_mm"] == 0.05
    assert figures["two_delta_max_mm"] == max(p["two_delta_max_mm"] for p in figures["positions"])
    assert figures["range_mm"]["x"] == pytest.approx(2 * figures["half_range_mm"]["x"])
    assert figures["procedure"]["missing"] == ["1 more position(s): the plan needs 3, 2 measured"]
    code, figures, _ = run(["spat", "--parameters", str(nominal), "--joints", files[0]], capsys)
    assert code == 0 and "pass" not in figures and "positions" not in figures
    code, _, err = run([*argv[:4], files[0], "--mpe", "-1"], capsys)
    assert code == 2 and "positive" in err
