"""Restarting the daemon loses no probe trigger fired after first contact (SPEC section 11.2).

The arm is a separate `aacmm-daemon emulate` process, so it keeps its boot, its clock and its
event ring while `aacmm-daemon serve --serial` is stopped with SIGTERM and started again on the
same store: every trigger it printed after the first daemon met it, those fired while no daemon
ran included, must end up in the open session exactly once, and none fired before.
"""

from __future__ import annotations

import os
import re
import signal
import sqlite3
import subprocess
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest
from waiting import wait_for as poll

REPO_ROOT = Path(__file__).resolve().parents[2]
LISTENING = re.compile(r"API listening on http://127\.0\.0\.1:(\d+)/")
TRIGGER_EVERY_S = 0.25
START_TIMEOUT_S = 60.0

pytestmark = pytest.mark.timeout(120)


def _environment() -> dict[str, str]:
    environment = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("AACMM_", "NOTIFY_SOCKET", "WATCHDOG_"))
    }
    environment["PYTHONPATH"] = str(REPO_ROOT)
    return environment


def _until(condition: Callable[[], bool], timeout: float, what: str) -> None:
    poll(condition, timeout, what)


class Emulator:
    """`aacmm-daemon emulate --pty`: the arm, outliving the daemons; collects TRIGGER ids."""

    def __init__(self, link: Path) -> None:
        argv = ["emulate", "--pty", "--link", str(link), "--trigger-every", str(TRIGGER_EVERY_S)]
        self.process = subprocess.Popen(
            [sys.executable, "-m", "aacmm_daemon", *argv],
            cwd=REPO_ROOT,
            env=_environment(),
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        self.triggers: list[int] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            if line.startswith("TRIGGER "):
                self.triggers.append(int(line.split()[1]))

    def fired(self) -> int:
        """The highest event id printed so far (0 before the first)."""
        return self.triggers[-1] if self.triggers else 0

    def stop(self) -> None:
        self.process.terminate()
        self.process.wait(10)
        self._reader.join(5)


class Served:
    """`aacmm-daemon serve --serial LINK` on a store that outlives it."""

    def __init__(self, tmp_path: Path, link: Path, name: str) -> None:
        config = tmp_path / "config.toml"
        config.write_text("")
        self.log = tmp_path / f"{name}.log"
        argv = ["serve", "--serial", str(link), "--http-port", "0", "--config", str(config)]
        argv += ["--data-dir", str(tmp_path / "data")]
        with self.log.open("w") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "aacmm_daemon", *argv],
                cwd=REPO_ROOT,
                env=_environment(),
                stdout=subprocess.DEVNULL,
                stderr=log,
            )
        _until(self._listening, START_TIMEOUT_S, f"{name} to listen")
        self.http = httpx.Client(base_url=self.base_url, timeout=30.0)
        _until(self.connected, START_TIMEOUT_S, f"{name} to connect to the arm")

    def _listening(self) -> bool:
        if self.process.poll() is not None:
            raise AssertionError(f"the daemon exited: {self.log.read_text()}")
        match = LISTENING.search(self.log.read_text())
        if match:
            self.base_url = f"http://127.0.0.1:{match.group(1)}"
        return match is not None

    def connected(self) -> bool:
        return bool(self.http.get("/v1/device").json()["connected"])

    def event_ids(self, session_id: int) -> list[int]:
        points = self.http.get(f"/v1/sessions/{session_id}/points").json()["points"]
        return [p["event_id"] for p in points if p["event_id"] is not None]

    def terminate(self) -> None:
        self.http.close()
        self.process.send_signal(signal.SIGTERM)
        assert self.process.wait(30) == 0, self.log.read_text()

    def kill(self) -> None:
        self.http.close()
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()


@pytest.fixture
def emulator(tmp_path: Path) -> Iterator[Emulator]:
    started = Emulator(tmp_path / "arm")
    yield started
    started.stop()


def test_triggers_fired_while_the_daemon_restarts_are_stored_exactly_once(
    tmp_path: Path, emulator: Emulator
) -> None:
    link = tmp_path / "arm"
    _until(lambda: emulator.fired() >= 2, 10.0, "triggers fired before any daemon ran")
    unowned = emulator.fired()
    first = Served(tmp_path, link, "first")
    try:
        session = first.http.post("/v1/sessions", json={"name": "restart"}).json()["id"]
        _until(first.connected, 10.0, "the arm connected")
        met_after = emulator.fired()  # the ids above were surely latched after first contact
        first.terminate()
    finally:
        first.kill()
    with sqlite3.connect(tmp_path / "data" / "aacmm.sqlite3") as conn:
        [(t0,)] = conn.execute("SELECT t0_ticks FROM arm_boot_records").fetchall()
    assert t0 > 0, "first contact was recorded before the daemon stopped"
    down_from = emulator.fired() + 1
    _until(lambda: emulator.fired() >= down_from + 1, 10.0, "triggers fired with no daemon")
    second = Served(tmp_path, link, "second")
    try:
        last = emulator.fired()
        _until(lambda: last in second.event_ids(session), 10.0, "the triggers reach the session")
        stored = second.event_ids(session)
    finally:
        second.kill()
    assert len(stored) == len(set(stored)), f"a trigger was stored twice: {stored}"
    assert set(range(met_after + 1, last + 1)) <= set(stored), (
        f"triggers {met_after + 1}..{last} must all be stored, got {sorted(stored)}"
    )
    assert {down_from, down_from + 1} <= set(stored), "fired while no daemon ran"
    assert min(stored) > unowned, "the triggers fired before any daemon ran belong to nobody"
    assert sorted(stored) == list(range(min(stored), max(stored) + 1))
