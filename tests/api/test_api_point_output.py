"""Generic point output of a running daemon: one `X,Y,Z[,I,J,K]` line per probe trigger to a
program's TCP input (reconnecting), to clients of the daemon's own port, and to a serial port."""

from __future__ import annotations

import os
import select
import socket
import tty
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from api_helpers import RunningDaemon, wait_until

from aacmm_daemon.point_outputs import OutputError, parse_target

TIMEOUT_S = 20.0


@pytest.fixture(scope="module")
def program() -> Iterator[socket.socket]:
    """The inspection program's generic TCP input: it listens, the daemon connects."""
    sock = socket.create_server(("127.0.0.1", 0))
    sock.settimeout(TIMEOUT_S)
    yield sock
    sock.close()


@pytest.fixture(scope="module")
def serial_pair() -> Iterator[tuple[int, str]]:
    master, slave = os.openpty()
    tty.setraw(slave)
    yield master, os.ttyname(slave)
    os.close(master)
    os.close(slave)


@pytest.fixture(scope="module")
def emulator_options(program: socket.socket, serial_pair: tuple[int, str]) -> tuple[str, ...]:
    port = program.getsockname()[1]
    return (
        "--point-output",
        f"tcp://127.0.0.1:{port}?ijk=1",
        "--point-output",
        "tcp-listen://127.0.0.1:0",
        "--point-output",
        serial_pair[1],
    )


def read_line(sock: socket.socket) -> str:
    data = b""
    while not data.endswith(b"\r\n"):
        chunk = sock.recv(4096)
        assert chunk, "the daemon closed the output"
        data += chunk
    return data.decode("ascii")


def stored_trigger(http: httpx.Client, session_id: int, event_id: int) -> dict[str, Any]:
    points = http.get(f"/v1/sessions/{session_id}/points").json()["points"]
    return next(p for p in points if p["event_id"] == event_id)


def expected_line(point: dict[str, Any], ijk: bool) -> str:
    text = f"{point['x_mm']:.4f},{point['y_mm']:.4f},{point['z_mm']:.4f}"
    if ijk:
        text += "," + ",".join(f"{v:.6f}" for v in point["ijk"])
    return text + "\r\n"


def test_every_trigger_reaches_every_output(
    emulated: RunningDaemon,
    http: httpx.Client,
    program: socket.socket,
    serial_pair: tuple[int, str],
) -> None:
    outputs = emulated.daemon.inspection.outputs
    session_id = http.post("/v1/sessions", json={"name": "outputs"}).json()["id"]
    connection, _ = program.accept()
    connection.settimeout(TIMEOUT_S)
    with connection, socket.create_connection(("127.0.0.1", outputs[1].port)) as client:
        client.settimeout(TIMEOUT_S)
        wait_until(lambda: all(o.connected for o in outputs), 20)
        event_id = http.post("/v1/emulator/trigger").json()["event_id"]
        first = read_line(connection)
        point = stored_trigger(http, session_id, event_id)
        assert first == expected_line(point, ijk=True)
        assert read_line(client) == expected_line(point, ijk=False)
        master = serial_pair[0]
        data = b""
        while not data.endswith(b"\r\n"):
            readable, _, _ = select.select([master], [], [], TIMEOUT_S)
            assert readable, "nothing on the serial port"
            data += os.read(master, 4096)
        assert data.decode("ascii") == expected_line(point, ijk=False)

    again, _ = program.accept()  # the program restarted: the daemon connects again
    with again:
        again.settimeout(TIMEOUT_S)
        wait_until(lambda: outputs[0].connected, 20)
        event_id = http.post("/v1/emulator/trigger").json()["event_id"]
        line = read_line(again)
        assert line == expected_line(stored_trigger(http, session_id, event_id), ijk=True)


@pytest.mark.parametrize(
    "text",
    ["tcp://host", "tcp-listen://10.0.0.1:5000", "http://x:1", "tcp://h:1?color=red", ""],
)
def test_bad_targets_are_explained(text: str) -> None:
    with pytest.raises(OutputError):
        parse_target(text)


def test_targets() -> None:
    assert parse_target("tcp://127.0.0.1:7000?ijk=1").ijk
    serial = parse_target("/dev/ttyUSB0?baud=115200")
    assert (serial.kind, serial.address, serial.baudrate) == ("serial", "/dev/ttyUSB0", 115200)
