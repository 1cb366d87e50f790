"""The OpenAPI schema states what the server enforces: schemathesis (every check, stateful
too, deterministic generation) finds nothing against a real daemon, with and without a token.

Bounded: a few examples per operation, one worker; the coverage phase (every boundary the
schema states) runs once, on the daemon without a token. The live SSE stream is left out: it
never ends, and its messages are checked by the stream tests.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from api_helpers import TOKEN, RunningDaemon, clean_environment, running_daemon

CONFIG = Path(__file__).with_name("schemathesis.toml")
SCHEMATHESIS = Path(sys.executable).with_name("schemathesis")
RUN_TIMEOUT_S = 300
"""Generous: on a loaded machine an emulator scenario of 200 touches takes several seconds."""


def _schemathesis(daemon: RunningDaemon, phases: str, *extra: str) -> None:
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


@pytest.mark.timeout(2 * RUN_TIMEOUT_S)
def test_schemathesis_finds_nothing_without_a_token(emulated: RunningDaemon) -> None:
    _schemathesis(emulated, "coverage,fuzzing,stateful")


@pytest.fixture(scope="module")
def guarded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningDaemon]:
    with pytest.MonkeyPatch.context() as patch:
        clean_environment(patch)
        patch.setenv("AACMM_API_TOKEN", TOKEN)
        with running_daemon(tmp_path_factory.mktemp("contract"), "--emulator") as running:
            yield running


@pytest.mark.timeout(2 * RUN_TIMEOUT_S)
def test_schemathesis_finds_nothing_with_a_token_given_or_not(guarded: RunningDaemon) -> None:
    _schemathesis(guarded, "fuzzing,stateful", "--header", f"Authorization: Bearer {TOKEN}")
    _schemathesis(guarded, "fuzzing,stateful")
