"""scripts/demo and scripts/test install only when .venv is missing or pyproject.toml changed.

The install logic (scripts/venv-setup) runs for real in bash, in a scratch copy of the project
files it reads; the Python it would call is a stand-in that records its arguments, so the test
sees exactly which pip calls a start makes, without a network.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RECORDING_PYTHON = """#!/usr/bin/env bash
echo "$*" >> "{log}"
if [ "$1 $2" = "-m venv" ]; then
  mkdir -p "$3/bin" && cp "$0" "$3/bin/python"
fi
"""


def project(tmp_path: Path) -> tuple[Path, Path]:
    """A scratch project with pyproject.toml and the setup script; its fake system Python."""
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    (tmp_path / "scripts").mkdir()
    shutil.copy(ROOT / "scripts" / "venv-setup", tmp_path / "scripts" / "venv-setup")
    log = tmp_path / "calls.log"
    python = tmp_path / "system-python"
    python.write_text(RECORDING_PYTHON.format(log=log))
    python.chmod(0o755)
    return log, python


def start(tmp_path: Path, python: Path, extra: str) -> str:
    result = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", f'. scripts/venv-setup; ensure_venv "{extra}"'],
        cwd=tmp_path,
        env={"PATH": "/usr/bin:/bin", "PYTHON": str(python)},
        capture_output=True,
        text=True,
        check=True,
    )
    return result.stderr


def calls(log: Path) -> list[str]:
    return log.read_text().splitlines() if log.exists() else []


def test_first_start_installs_with_progress_and_later_starts_make_no_pip_call(
    tmp_path: Path,
) -> None:
    log, python = project(tmp_path)
    message = start(tmp_path, python, "")
    assert "takes a few minutes" in message
    assert calls(log) == ["-m venv .venv", "-m pip install --upgrade pip", "-m pip install -e ."]
    assert all("--quiet" not in call for call in calls(log)), "the first install shows progress"
    log.unlink()
    assert start(tmp_path, python, "") == ""
    assert calls(log) == [], "a second start must not call pip (it has to work offline)"


def test_a_changed_pyproject_or_a_new_extra_reinstalls_once(tmp_path: Path) -> None:
    log, python = project(tmp_path)
    start(tmp_path, python, "test")
    log.unlink()
    start(tmp_path, python, "")
    assert calls(log) == [], "a venv with the test extra serves the demo too"
    with (tmp_path / "pyproject.toml").open("a") as file:
        file.write("\n# a new dependency\n")
    message = start(tmp_path, python, "test")
    assert "pyproject.toml changed" in message
    assert calls(log) == ["-m pip install -e .[test]"]
    log.unlink()
    start(tmp_path, python, "test")
    assert calls(log) == []
