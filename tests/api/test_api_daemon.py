"""The composition root: first start seeding, READY with and without an arm, serial mode."""

from __future__ import annotations

import os
import signal
import socket
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from api_helpers import RunningDaemon, clean_environment, problem, start_daemon

from aacmm_daemon.kinematics import ParameterSet


@pytest.fixture
def manager(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[socket.socket]:
    """systemd's end of sd_notify."""
    clean_environment(monkeypatch)
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
        sock.bind(str(tmp_path / "notify"))
        sock.settimeout(20)
        monkeypatch.setenv("NOTIFY_SOCKET", str(tmp_path / "notify"))
        yield sock


def test_ready_once_connected_and_nominal_seeded_as_set_1(
    tmp_path: Path, manager: socket.socket
) -> None:
    running = start_daemon(tmp_path, "--emulator")
    try:
        ready = manager.recv(4096).decode().splitlines()
        assert ready[0] == "READY=1"
        assert "connected" in ready[1] and "waiting" not in ready[1]
        with running.client() as http:
            active = http.get("/v1/parameters/active").json()
            assert active["id"] == 1
            assert ParameterSet.from_dict(active["parameters"]) == ParameterSet.nominal()
            history = http.get("/v1/parameters").json()["parameter_sets"]
            assert [(s["id"], s["source"]) for s in history] == [(1, "nominal")]
            http.post("/v1/parameters/1/activate")
    finally:
        running.stop()
    assert manager.recv(4096) == b"STOPPING=1"
    restarted = start_daemon(tmp_path, "--emulator")
    try:
        with restarted.client() as http:
            assert len(http.get("/v1/parameters").json()["parameter_sets"]) == 1
    finally:
        restarted.stop()


def test_serial_mode_without_an_arm_is_ready_and_waiting(
    tmp_path: Path, manager: socket.socket
) -> None:
    device = str(tmp_path / "no-such-tty")
    running: RunningDaemon = start_daemon(tmp_path, "--serial", device)
    try:
        ready = manager.recv(4096).decode().splitlines()
        assert ready == [
            "READY=1",
            f"STATUS=API on 127.0.0.1:{running.daemon.port}; waiting for the arm on {device}",
        ]
        with running.client() as http:
            health = http.get("/healthz").json()
            assert health["status"] == "ok" and not health["connected"]
            assert health["reader_alive"]
            device_status = http.get("/v1/device").json()
            assert device_status["mode"] == "serial" and device_status["url"] == device
            assert not device_status["connected"]
            assert http.get("/v1/points/latest").status_code == 404
            for method, path in (("POST", "/v1/emulator/trigger"), ("GET", "/v1/emulator/truth")):
                problem = http.request(method, path)
                assert problem.status_code == 404
                assert "--emulator" in problem.json()["detail"]
            session = http.post("/v1/sessions", json={"name": "no arm"}).json()
            capture = http.post(f"/v1/sessions/{session['id']}/points")
            assert capture.status_code == 503
            assert "connected" in capture.json()["detail"]
            assert "/v1/emulator/pose" not in http.get("/openapi.json").json()["paths"]
    finally:
        running.stop()


def test_a_busy_port_is_a_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    clean_environment(monkeypatch)
    with socket.create_server(("127.0.0.1", 0)) as busy:
        port = busy.getsockname()[1]
        with pytest.raises(RuntimeError, match="did not start"):
            start_daemon(tmp_path, "--emulator", "--http-port", str(port))


def test_openapi_documents_units(http: httpx.Client) -> None:
    schema = http.get("/openapi.json").json()
    components = schema["components"]["schemas"]
    assert "mm" in components["LatestPoint"]["properties"]["x_mm"]["description"]
    assert "degrees" in str(components["EmulatorPose"]["properties"]["q_deg"])
    invalid = schema["paths"]["/v1/sessions"]["post"]["responses"]["422"]["content"]
    assert invalid == {
        "application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}
    }
    trigger = components["TriggerMessage"]["properties"]
    assert trigger["type"]["const"] == "trigger" and "point_id" in trigger
    sse = schema["paths"]["/v1/points/events"]["get"]["responses"]["200"]["content"]
    assert {"$ref": "#/components/schemas/ButtonMessage"} in sse["text/event-stream"]["schema"][
        "oneOf"
    ]
    paths = schema["paths"]
    for path in (
        "/v1/device",
        "/v1/points/latest",
        "/v1/sessions/{session_id}/points",
        "/v1/calibrations",
        "/v1/parameters/active",
        "/v1/emulator/pose",
        "/healthz",
    ):
        assert path in paths


def test_emulator_options_come_from_the_config_file_and_the_flags(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    clean_environment(monkeypatch)
    monkeypatch.setenv("AACMM_EMULATOR__DROP_RATE", "0")
    config = tmp_path / "serve.toml"
    config.write_text(
        'log_level = "WARNING"\n[emulator]\nseed = 3\npose_deg = [1, 2, 3, 4, 5, 6]\n'
    )
    running = start_daemon(tmp_path, "--emulator", "--config", str(config), "--seed", "5")
    try:
        arm = running.context.emulator
        assert arm.seed == 5  # the flag wins over the file
        assert arm.q_deg().tolist() == [1, 2, 3, 4, 5, 6]  # the file's pose, no flag given
        with running.client() as http:
            assert http.get("/v1/emulator/pose").json() == {"q_deg": [1, 2, 3, 4, 5, 6]}
    finally:
        running.stop()


def test_the_emulated_arm_runs_in_its_own_process_and_its_death_is_a_503(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    clean_environment(monkeypatch)
    running = start_daemon(tmp_path, "--emulator", "--pose", "1,2,3,4,5,6")
    try:
        arm = running.context.emulator
        assert arm.pid is not None and arm.pid != os.getpid()
        with running.client() as http:
            assert http.post("/v1/emulator/trigger").json() == {"event_id": 1}
            os.kill(arm.pid, signal.SIGKILL)
            gone = problem(http.post("/v1/emulator/trigger"), 503)
            assert gone["type"].endswith(":emulator-unavailable")
            assert "has ended" in gone["detail"]
            assert problem(http.get("/v1/emulator/truth"), 503)
            assert http.get("/healthz").status_code == 200  # the daemon itself lives on
    finally:
        running.stop()
