"""`aacmm-daemon fk` and `aacmm-daemon calibrate` end to end, on files in a temporary folder."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from aacmm_daemon.cli import calibrate, fk
from aacmm_daemon.kinematics import PARAMETER_NAMES, ParameterSet, probe_points
from aacmm_daemon.observations_io import OBSERVATION_COLUMNS

ROOT = Path(__file__).resolve().parents[2]


def run(
    module: ModuleType, argv: list[str], capsys: pytest.CaptureFixture[str]
) -> tuple[int, str, str]:
    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    code = module.run(parser.parse_args(argv))
    out, err = capsys.readouterr()
    return code, out, err


def write_observations(path: Path, q: np.ndarray, reference: np.ndarray) -> Path:
    rows = [",".join(OBSERVATION_COLUMNS)]
    rows += [",".join(repr(float(v)) for v in (*a, *b)) for a, b in zip(q, reference, strict=True)]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


@pytest.fixture
def files(tmp_path: Path, paper: Any) -> dict[str, Path]:
    nominal = tmp_path / "nominal.json"
    nominal.write_text(json.dumps(paper.nominal.to_dict()), encoding="utf-8")
    obs = write_observations(
        tmp_path / "obs.csv", paper.q_id, probe_points(paper.truth, paper.q_id)
    )
    val = write_observations(
        tmp_path / "val.csv", paper.q_val, probe_points(paper.truth, paper.q_val)
    )
    return {"nominal": nominal, "obs": obs, "val": val, "out": tmp_path / "report.json"}


def test_fk_prints_full_precision_points(
    files: dict[str, Path], paper: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(
        fk, ["--parameters", str(files["nominal"]), "--joints", str(files["obs"])], capsys
    )
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert lines[0] == "x_mm,y_mm,z_mm"
    printed = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    assert np.array_equal(printed, probe_points(paper.nominal, paper.q_id))


def test_calibrate_writes_the_report(
    files: dict[str, Path], paper: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = [
        "--nominal",
        str(files["nominal"]),
        "--observations",
        str(files["obs"]),
        "--validation",
        str(files["val"]),
        "--out",
        str(files["out"]),
    ]
    code, out, err = run(calibrate, argv, capsys)
    assert code == 0 and err == ""
    assert "Rank 23 of 25" in out and "theta6" in out and "Residuals on the validation poses" in out
    report = json.loads(files["out"].read_text())
    assert report["fixed"] == ["theta6", "alpha6"] and report["rank"] == 23
    identified = ParameterSet.from_dict(report["parameters"])
    assert abs(identified.value("a2") - paper.truth.value("a2")) < 1e-9
    assert abs(report["validation"]["after"]["distance"]["max_mm"]) < 1e-9


def test_calibrate_from_an_observation_set_with_free_list(
    files: dict[str, Path], paper: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    reference = probe_points(paper.truth, paper.q_id)
    document = {
        "reference_points": [
            {"q_deg": list(q), "xyz_mm": list(r)}
            for q, r in zip(paper.q_id, reference, strict=True)
        ]
    }
    obs = files["obs"].with_suffix(".json")
    obs.write_text(json.dumps(document))
    argv = [
        "--nominal",
        str(files["nominal"]),
        "--observations",
        str(obs),
        "--out",
        str(files["out"]),
        "--free",
        ",".join(PARAMETER_NAMES),
    ]
    code, _, _ = run(calibrate, argv, capsys)
    assert code == 0
    report = json.loads(files["out"].read_text())
    assert report["parameter_count"] == 27 and report["rank"] == 23
    assert report["fixed"] == ["probe_x", "probe_y", "theta6", "alpha6"]


@pytest.mark.parametrize(
    ("case", "message"),
    [
        ("missing file", "cannot read observations file"),
        ("bad csv", "line 3, column q2_deg: 'oops' is not a number"),
        ("distance only", "distances[0]: 'A' is not a fixed point of this set"),
        ("unknown free", "unknown parameter name(s) in the free list: 'a9'"),
        ("bad nominal", "joints: expected a list of 6 joint objects"),
        ("too few", "capture at least 8 poses"),
    ],
)
def test_calibrate_errors_are_one_line(
    case: str, message: str, files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    obs, nominal, extra = files["obs"], files["nominal"], []
    if case == "missing file":
        obs = obs.with_name("absent.csv")
    elif case == "bad csv":
        lines = obs.read_text().splitlines()
        lines[2] = lines[2].split(",", 2)[0] + ",oops," + lines[2].split(",", 2)[2]
        obs.write_text("\n".join(lines))
    elif case == "distance only":
        obs = obs.with_suffix(".json")
        obs.write_text(
            json.dumps(
                {"reference_points": [], "distances": [{"between": ["A", "B"], "length_mm": 600}]}
            )
        )
    elif case == "unknown free":
        extra = ["--free", "a1,a9"]
    elif case == "bad nominal":
        nominal.write_text(json.dumps({"model": "dh", "joints": [], "probe_mm": [0, 0, 98]}))
    elif case == "too few":
        obs.write_text("\n".join(obs.read_text().splitlines()[:8]))
    argv = [
        "--nominal",
        str(nominal),
        "--observations",
        str(obs),
        "--out",
        str(files["out"]),
        *extra,
    ]
    code, out, err = run(calibrate, argv, capsys)
    assert code == 2 and out == ""
    assert err.startswith("aacmm-daemon calibrate: error: ") and err.count("\n") == 1
    assert message in err
    assert not files["out"].exists()


def test_fk_errors_are_one_line(files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    files["obs"].write_text("q1_deg,q2_deg\n1,2\n")
    code, out, err = run(
        fk, ["--parameters", str(files["nominal"]), "--joints", str(files["obs"])], capsys
    )
    assert code == 2 and out == "" and err.count("\n") == 1 and "missing q3_deg" in err
    code, _, err = run(
        fk, ["--parameters", "/nonexistent/p.json", "--joints", str(files["obs"])], capsys
    )
    assert code == 2 and "cannot read parameter file /nonexistent/p.json" in err


def console(*argv: str) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "aacmm_daemon", *argv]
    return subprocess.run(
        command, capture_output=True, text=True, cwd=ROOT, timeout=60, check=False
    )


def test_console_entry_point(files: dict[str, Path]) -> None:
    done = console("fk", "--parameters", str(files["nominal"]), "--joints", str(files["obs"]))
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[0] == "x_mm,y_mm,z_mm"
    assert len(done.stdout.splitlines()) == 51
    absent = str(files["obs"].with_name("absent.csv"))
    failed = console(
        "calibrate",
        "--nominal",
        str(files["nominal"]),
        "--observations",
        absent,
        "--out",
        str(files["out"]),
    )
    assert failed.returncode == 2 and failed.stdout == ""
    assert failed.stderr.count("\n") == 1 and "Traceback" not in failed.stderr


def test_calibrate_with_an_error_model_and_temperatures(
    tmp_path: Path, paper: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    from aacmm_daemon.kinematics.error_scenarios import thermal_block, with_errors

    truth = with_errors(
        paper.truth, seed=2, harmonics_arcsec=10.0, thermal=thermal_block(), excess_k=4.0
    )
    nominal = with_errors(paper.nominal, seed=0, thermal=thermal_block())
    (tmp_path / "nominal.json").write_text(json.dumps(nominal.to_dict()), encoding="utf-8")
    obs = write_observations(tmp_path / "obs.csv", paper.q_id, probe_points(truth, paper.q_id))
    val = write_observations(tmp_path / "val.csv", paper.q_val, probe_points(truth, paper.q_val))
    out = tmp_path / "report.json"
    common = ["--nominal", str(tmp_path / "nominal.json"), "--observations", str(obs)]
    argv = [*common, "--validation", str(val), "--out", str(out)]
    code, text, err = run(
        calibrate, [*argv, "--model", "dh+harmonics", "--temperatures", "24"], capsys
    )
    assert code == 0 and err == "", err
    report = json.loads(out.read_text())
    assert report["model"] == "dh+harmonics+thermal" and report["temperatures_c"] == [24.0] * 7
    assert "h1_c1" in report["identified"] and "h1_c1" in text
    assert report["validation"]["after"]["distance"]["max_mm"] < 1e-6
    code, _, err = run(calibrate, [*argv, "--model", "dh+gravity"], capsys)
    assert code == 2 and "unknown block(s) 'gravity'" in err
    code, _, err = run(calibrate, [*argv, "--temperatures", "24,hot"], capsys)
    assert code == 2 and "--temperatures" in err
