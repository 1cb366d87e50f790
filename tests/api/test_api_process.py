"""`aacmm-daemon serve` as a real process: kill -9 loses no acknowledged point; SIGTERM is clean."""

from __future__ import annotations

import asyncio
import json
import os
import re
import signal
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import websockets
from waiting import wait_for

REPO_ROOT = Path(__file__).resolve().parents[2]
LISTENING = re.compile(r"API listening on http://127\.0\.0\.1:(\d+)/")

pytestmark = pytest.mark.timeout(120)


class Served:
    def __init__(self, tmp_path: Path, name: str) -> None:
        config = tmp_path / "config.toml"
        config.write_text("")
        self.log = tmp_path / f"{name}.log"
        environment = {k: v for k, v in os.environ.items() if not k.startswith("AACMM_")}
        environment.pop("NOTIFY_SOCKET", None)
        environment["PYTHONPATH"] = str(REPO_ROOT)
        argv = ["serve", "--emulator", "--pose", "10,20,30,40,50,60", "--http-port", "0"]
        argv += ["--data-dir", str(tmp_path / "data"), "--config", str(config)]
        with self.log.open("w") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "aacmm_daemon", *argv],
                cwd=REPO_ROOT,
                env=environment,
                stdout=subprocess.DEVNULL,
                stderr=log,
            )
        self.base_url = f"http://127.0.0.1:{self._port()}"

    def _port(self) -> int:
        def listening() -> re.Match[str] | None:
            if self.process.poll() is not None:
                raise AssertionError(f"the daemon exited: {self.log.read_text()}")
            return LISTENING.search(self.log.read_text())

        wait_for(listening, 60.0, "the daemon to listen")
        match = listening()
        assert match is not None
        return int(match.group(1))

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()


@pytest.fixture
def served(tmp_path: Path) -> Iterator[Served]:
    started = Served(tmp_path, "first")
    yield started
    started.stop()


def announced_triggers(
    ws_url: str, found: list[int], stop: threading.Event, connected: threading.Event
) -> None:
    """Point ids of the triggers the stream announced (until the daemon dies)."""

    async def listen() -> None:
        try:
            async with websockets.connect(f"{ws_url}/v1/points/stream?rate_hz=1") as ws:
                connected.set()
                while not stop.is_set():
                    message = json.loads(await ws.recv())
                    if message["type"] == "trigger":
                        found.append(message["point_id"])
        except (websockets.ConnectionClosed, OSError):
            return

    asyncio.run(listen())


def test_kill_9_while_capturing_loses_no_acknowledged_point(tmp_path: Path, served: Served) -> None:
    with httpx.Client(base_url=served.base_url, timeout=10) as http:
        session_id = http.post("/v1/sessions", json={"name": "crash"}).json()["id"]
        announced: list[int] = []
        stop, connected = threading.Event(), threading.Event()
        ws_url = served.base_url.replace("http", "ws")
        listener = threading.Thread(
            target=announced_triggers, args=(ws_url, announced, stop, connected)
        )
        listener.start()
        assert connected.wait(30), "the stream listener never connected"
        acknowledged: list[int] = []
        killed = False
        try:
            for i in range(100_000):
                if i % 3 == 0:
                    http.post("/v1/emulator/trigger")
                response = http.post(f"/v1/sessions/{session_id}/points", json={"note": str(i)})
                assert response.status_code == 201, response.text
                acknowledged.append(response.json()["id"])
                if len(acknowledged) == 60 and not killed:
                    os.kill(served.process.pid, signal.SIGKILL)  # requests keep coming
                    killed = True
        except httpx.TransportError:
            pass
        stop.set()
        listener.join(10)
    served.process.wait()
    assert killed and len(acknowledged) >= 60 and len(announced) >= 5

    restarted = Served(tmp_path, "second")
    try:
        with httpx.Client(base_url=restarted.base_url, timeout=10) as http:
            points = http.get(f"/v1/sessions/{session_id}/points").json()["points"]
    finally:
        restarted.stop()
    stored = {p["id"] for p in points}
    assert set(acknowledged) <= stored
    assert set(announced) <= stored


def test_sigterm_with_open_streams_stops_cleanly(served: Served) -> None:
    with httpx.Client(base_url=served.base_url, timeout=10) as http:
        session_id = http.post("/v1/sessions", json={"name": "graceful"}).json()["id"]
        assert http.post(f"/v1/sessions/{session_id}/points").status_code == 201
        with http.stream("GET", "/v1/points/events") as events:
            assert events.status_code == 200
            served.process.send_signal(signal.SIGTERM)
            assert served.process.wait(timeout=30) == 0
    log = served.log.read_text()
    assert "stopped" in log and "Traceback" not in log
