"""Helpers of the API tests: a real daemon in a thread, and the technician's moves over HTTP.

The daemon is built exactly as `aacmm-daemon serve` builds it (the same argument parser and
composition root) and run in a background thread; tests talk to it over real HTTP and
WebSocket connections.
"""

from __future__ import annotations

import math
import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from waiting import wait_for as poll

from aacmm_daemon.cli import build_parser
from aacmm_daemon.cli.serve import build_daemon
from aacmm_daemon.daemon import Daemon
from aacmm_daemon.kinematics.inverse import joint_spread_deg

TOKEN = "test-token-0123456789abcdef"
PROBLEM = "application/problem+json"
START_TIMEOUT_S = 20.0
POSE_TOLERANCE_DEG = 1e-4
"""Five times the encoder resolution of the emulated arm (360 / 2**24 degrees)."""


@dataclass
class RunningDaemon:
    daemon: Daemon
    thread: threading.Thread
    base_url: str
    ws_url: str
    data_dir: Path

    @property
    def context(self) -> Any:
        return self.daemon.context

    def client(self, **kwargs: Any) -> httpx.Client:
        return httpx.Client(base_url=self.base_url, timeout=30.0, **kwargs)

    def stop(self) -> None:
        self.daemon.stop()
        self.thread.join(30)
        assert not self.thread.is_alive(), "the daemon did not stop"


def clean_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    """No AACMM_* setting or systemd variable of the developer's shell leaks into a test."""
    for name in list(os.environ):
        if name.startswith(("AACMM_", "NOTIFY_SOCKET", "WATCHDOG_", "STATE_DIRECTORY")):
            monkeypatch.delenv(name)


def start_daemon(tmp: Path, *extra: str) -> RunningDaemon:
    config = tmp / "config.toml"
    # The emulated arm has a process of its own, but on a machine loaded to twice its cores it
    # can still miss its frames for most of a second.
    config.write_text('log_level = "WARNING"\nstale_timeout_s = 2.5\n')
    data_dir = tmp / "data"
    argv = ["serve", "--config", str(config), "--data-dir", str(data_dir), "--http-port", "0"]
    args = build_parser().parse_args([*argv, *extra])
    daemon = build_daemon(args)
    outcome: list[BaseException] = []

    def run() -> None:
        try:
            daemon.run()
        except BaseException as exc:
            outcome.append(exc)

    thread = threading.Thread(target=run, name="test-daemon", daemon=True)
    thread.start()
    deadline = time.monotonic() + START_TIMEOUT_S
    while not daemon.listening.wait(0.05):
        if outcome or time.monotonic() > deadline:
            daemon.stop()
            raise RuntimeError(f"the daemon did not start: {outcome}")
    base = f"127.0.0.1:{daemon.port}"
    return RunningDaemon(daemon, thread, f"http://{base}", f"ws://{base}", data_dir)


@contextmanager
def running_daemon(tmp: Path, *extra: str, connected: bool = True) -> Iterator[RunningDaemon]:
    """A started daemon (connected to its arm, unless told not to wait), stopped afterwards."""
    running = start_daemon(tmp, *extra)
    try:
        if connected:
            assert running.context.link.wait_connected(START_TIMEOUT_S), "the arm never connected"
        yield running
    finally:
        running.stop()


def problem(response: httpx.Response, status: int) -> dict[str, Any]:
    """The RFC 9457 problem an error response must be, with the status expected."""
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == PROBLEM
    body = response.json()
    assert body["status"] == status and body["title"] and body["detail"] and body["type"]
    return body


def error_fields(response: httpx.Response) -> list[str]:
    """The fields a 422 problem names."""
    return [error["field"] for error in problem(response, 422)["errors"]]


def angle_error(a: Sequence[float], b: Sequence[float]) -> float:
    return float(joint_spread_deg(np.asarray(a, dtype=float), np.asarray(b, dtype=float)))


def wait_for_point(
    http: httpx.Client,
    q_deg: Sequence[float],
    *,
    parameter_set_id: int | None = None,
    timeout_s: float = 5.0,
) -> dict[str, Any]:
    """The first live point at this pose (and computed with this set, when given)."""
    found: list[dict[str, Any]] = []

    def at_pose() -> bool:
        response = http.get("/v1/points/latest")
        if response.status_code != 200:
            return False
        point = response.json()
        fresh = angle_error(point["q_deg"], q_deg) < POSE_TOLERANCE_DEG
        if fresh and parameter_set_id in (None, point["parameter_set_id"]):
            found.append(point)
        return bool(found)

    poll(at_pose, timeout_s, f"a point at pose {list(q_deg)}")
    return found[0]


def move_to(http: httpx.Client, q_deg: Sequence[float], **wait: Any) -> dict[str, Any]:
    response = http.post("/v1/emulator/pose", json={"q_deg": list(q_deg)})
    assert response.status_code == 200, response.text
    return wait_for_point(http, q_deg, **wait)


def truth(http: httpx.Client) -> list[float]:
    body = http.get("/v1/emulator/truth").json()
    return [body["x_mm"], body["y_mm"], body["z_mm"]]


def distance(a: Sequence[float], b: Sequence[float]) -> float:
    return math.dist(a, b)


def wait_until(condition: Callable[[], bool], timeout_s: float = 5.0) -> None:
    poll(condition, timeout_s)


def stream_items(message: dict[str, Any]) -> list[dict[str, Any]]:
    """A WebSocket stream message as the point, trigger and button messages it carries: a
    "points" message is several point messages sent in one."""
    return list(message["points"]) if message["type"] == "points" else [message]
