"""Running schemathesis against a real daemon, for the two contract test modules.

Bounded: a few examples per operation, one worker. The live SSE stream is left out: it never
ends, and its messages are checked by the stream tests.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from api_helpers import RunningDaemon

CONFIG = Path(__file__).with_name("schemathesis.toml")
SCHEMATHESIS = Path(sys.executable).with_name("schemathesis")
RUN_TIMEOUT_S = 300
"""Generous: on a loaded machine an emulator scenario of 200 touches takes several seconds."""


def run_schemathesis(daemon: RunningDaemon, phases: str, *extra: str) -> None:
    """Every check, stateful too, deterministic generation; fails with schemathesis' report."""
    argv = [str(SCHEMATHESIS), "--config-file", str(CONFIG), "run"]
    argv += [f"{daemon.base_url}/openapi.json", "--checks", "all", "--max-examples", "5"]
    argv += ["--generation-deterministic", "--phases", phases, "--workers", "1", "--no-color"]
    argv += ["--exclude-path", "/v1/points/events", "--request-timeout", "120"]
    argv += ["--max-response-time", "120", *extra]  # correctness here, not speed
    environment = {k: v for k, v in os.environ.items() if not k.startswith("SCHEMATHESIS_")}
    result = subprocess.run(
        argv,
        capture_output=True,
        text=True,
        timeout=RUN_TIMEOUT_S,
        env=environment,
        cwd=daemon.data_dir.parent,  # its crash cache there: every run starts afresh
        check=False,
    )
    assert result.returncode == 0, result.stdout[-6000:] + result.stderr[-2000:]
