"""One default per figure: the CLI and the API give the same figures for the same data, and
every CLI error about a file names the file and what is wrong in it.

The API side is a real daemon on the emulated arm; the CLI side runs the `aacmm-daemon` entry
point (in this process, for speed) on the joint angles and the parameter set exported from
that daemon.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from artefact_helpers import record, verify

from aacmm_daemon.cli import main
from aacmm_daemon.kinematics import paper_truth, probe_points

SPHERE = {"kind": "sphere", "id": "S1", "center_mm": [700, 0, 100], "diameter_mm": 25.4}
ARTICULATIONS = 3


@dataclass(frozen=True)
class Done:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]) -> Any:
    """Run `aacmm-daemon ARGS...` in directory `cwd`; its exit code and output."""

    def run(*args: str, cwd: Path) -> Done:
        before = Path.cwd()
        os.chdir(cwd)
        try:
            code = main(list(args))
        finally:
            os.chdir(before)
        out, err = capsys.readouterr()
        return Done(code, out, err)

    return run


def write_joints(path: Path, points: list[dict[str, Any]]) -> str:
    rows = ["q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg"]
    rows += [",".join(repr(q) for q in point["q_deg"]) for point in points]
    path.write_text("\n".join(rows) + "\n")
    return str(path)


@pytest.fixture(scope="module")
def sphere_sessions(emulated: Any) -> list[int]:
    """One sphere measured in three articulations, with a few µm of seating scatter."""
    with emulated.client() as http:
        return [
            record(
                http,
                f"sphere, articulation {i}",
                **SPHERE,
                count=6,
                seating_noise_mm=0.005,
                seed=20 + i,
            )
            for i in range(ARTICULATIONS)
        ]


@pytest.mark.parametrize("hold_radius", [False, True])
def test_l_dia_is_the_same_through_the_api_and_the_cli(
    http: httpx.Client, sphere_sessions: list[int], tmp_path: Path, hold_radius: bool, cli: Any
) -> None:
    options = {"hold_radius": True} if hold_radius else {}
    api = verify(http, "location", *sphere_sessions, **options)
    active = http.get("/v1/parameters/active").json()
    parameters = tmp_path / "active.json"
    parameters.write_text(json.dumps(active["parameters"]))
    files = [
        write_joints(tmp_path / f"a{s}.csv", http.get(f"/v1/sessions/{s}/points").json()["points"])
        for s in sphere_sessions
    ]
    artefact = http.get(f"/v1/sessions/{sphere_sessions[0]}").json()["artefact"]
    sizes = ["--diameter", str(artefact["diameter_mm"])]
    sizes += ["--ball-diameter", str(artefact["ball_diameter_mm"])]
    flags = ["--hold-radius"] if hold_radius else []
    done = cli("verify", "location", "--parameters", str(parameters), "--joints", *files,
               *sizes, *flags, cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    assert figures["radius"] == api["radius"] == ("held" if hold_radius else "fitted")
    assert figures["l_dia_mm"] == pytest.approx(api["l_dia_mm"], rel=1e-9, abs=1e-12)
    assert figures["center_radius_mm"] == api["center_radius_mm"]


def test_without_hold_radius_the_sizes_do_not_change_l_dia(
    http: httpx.Client, sphere_sessions: list[int]
) -> None:
    fitted = verify(http, "location", *sphere_sessions)
    held = verify(http, "location", *sphere_sessions, hold_radius=True)
    assert fitted["center_radius_mm"] is None and held["center_radius_mm"] == pytest.approx(15.7)
    assert fitted["l_dia_mm"] != pytest.approx(held["l_dia_mm"], rel=1e-6)


def good_joints(tmp_path: Path) -> str:
    return write_joints(tmp_path / "q.csv", [{"q_deg": [0, 10, 20, 30, 40, 50]}] * 3)


@pytest.mark.parametrize("command", ["fk", "spat", "calibrate"])
def test_a_missing_file_is_named_with_the_reason(tmp_path: Path, command: str, cli: Any) -> None:
    nominal = str(Path(__file__).resolve().parents[2] / "aacmm_daemon" / "data" / "nominal.json")
    argv = {
        "fk": ["fk", "--parameters", nominal, "--joints", "missing.csv"],
        "spat": ["verify", "spat", "--parameters", nominal, "--joints", "missing.csv"],
        "calibrate": ["calibrate", "--nominal", nominal, "--observations", "missing.csv",
                      "--out", "r.json"],
    }[command]  # fmt: skip
    done = cli(*argv, cwd=tmp_path)
    assert done.returncode == 2
    kind = "observations file" if command == "calibrate" else "joints file"
    assert f"cannot read {kind} missing.csv: No such file or directory" in done.stderr
    assert "Errno" not in done.stderr and done.stderr.count("\n") == 1


def test_a_json_syntax_error_names_the_file_line_and_column(tmp_path: Path, cli: Any) -> None:
    (tmp_path / "p.json").write_text('{"model": "dh",\n  "joints": [1,]\n}\n')
    done = cli("verify", "spat", "--parameters", "p.json", "--joints", good_joints(tmp_path),
               cwd=tmp_path)  # fmt: skip
    assert done.returncode == 2
    assert "parameter file p.json, line 2, column 16: not valid JSON" in done.stderr


def test_a_wrong_entry_names_the_file_and_the_entry(tmp_path: Path, cli: Any) -> None:
    (tmp_path / "p.json").write_text('{"joints": [], "probe_mm": [0, 0, 98]}')
    done = cli("fk", "--parameters", "p.json", "--joints", good_joints(tmp_path), cwd=tmp_path)
    assert done.returncode == 2
    assert "parameter file p.json: joints:" in done.stderr


def test_an_unwritable_report_is_named(tmp_path: Path, cli: Any) -> None:
    q_deg = np.random.default_rng(3).uniform(-180, 180, (40, 6))
    rows = np.hstack([q_deg, probe_points(paper_truth(), q_deg)])
    header = "q1_deg,q2_deg,q3_deg,q4_deg,q5_deg,q6_deg,x_mm,y_mm,z_mm"
    np.savetxt(tmp_path / "obs.csv", rows, delimiter=",", header=header, comments="")
    nominal = str(Path(__file__).resolve().parents[2] / "aacmm_daemon" / "data" / "nominal.json")
    done = cli("calibrate", "--nominal", nominal, "--observations", "obs.csv", "--out",
               "no-such-dir/r.json", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 2
    assert "cannot write the report no-such-dir/r.json: No such file or directory" in done.stderr
