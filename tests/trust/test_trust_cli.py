"""`aacmm-daemon calibrate` with --robust, a stated reference uncertainty and printed warnings."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from aacmm_daemon.cli import calibrate
from aacmm_daemon.kinematics import ParameterSet, paper_truth, probe_points
from aacmm_daemon.observations_io import OBSERVATION_COLUMNS


def _run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    parser = argparse.ArgumentParser()
    calibrate.add_arguments(parser)
    code = calibrate.run(parser.parse_args(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    rng = np.random.default_rng(21)
    q = 180.0 - rng.uniform(0.0, 360.0, (40, 6))
    points = probe_points(paper_truth(), q) + rng.normal(0.0, 0.010, (40, 3))
    points[5, 2] += 0.8
    rows = [",".join((*OBSERVATION_COLUMNS, "uncertainty_mm"))]
    rows += [
        ",".join(repr(float(v)) for v in (*a, *b, 0.010)) for a, b in zip(q, points, strict=True)
    ]
    obs = tmp_path / "obs.csv"
    obs.write_text("\n".join(rows) + "\n", encoding="utf-8")
    plain = tmp_path / "plain.csv"
    plain.write_text("\n".join(",".join(r.split(",")[:9]) for r in rows) + "\n", encoding="utf-8")
    nominal = tmp_path / "nominal.json"
    nominal.write_text(json.dumps(ParameterSet.nominal().to_dict()), encoding="utf-8")
    return {"obs": obs, "plain": plain, "nominal": nominal, "out": tmp_path / "r.json"}


def test_calibrate_flags_the_blunder_prints_the_warnings_and_keeps_the_operator(
    files: dict[str, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["--nominal", str(files["nominal"]), "--out", str(files["out"])]
    code, out, _ = _run([*base, "--observations", str(files["obs"]), "--operator", "M"], capsys)
    assert code == 0 and "[outliers]" in out and "Predicted error over the workspace" in out
    report = json.loads(files["out"].read_text())
    assert [p["index"] for p in report["points"] if p["outlier"]] == [5]
    assert report["traceability"]["operator"] == "M"
    assert report["traceability"]["software"]["name"] == "aacmm-daemon"
    assert report["variance_components"][0]["stated_mm"] == pytest.approx(0.010)
    assert "inconsistent_weights" not in [w["code"] for w in report["warnings"]]

    argv = [*base, "--observations", str(files["plain"]), "--robust", "off"]
    code, out, _ = _run([*argv, "--reference-uncertainty", "0.002"], capsys)
    report = json.loads(files["out"].read_text())
    assert code == 0 and report["robust"] == {**report["robust"], "mode": "off", "applied": False}
    assert report["variance_components"][0]["stated_mm"] == pytest.approx(0.002)
    assert "[inconsistent_weights]" in out

    with pytest.raises(SystemExit):
        _run([*argv, "--robust", "sometimes"], capsys)
