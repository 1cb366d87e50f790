"""The I++ DME server of a running daemon on the emulator, through real TCP and WebSocket
clients: a whole manual session, bad lines, motion commands, clients that vanish, two clients.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import websockets.sync.client
from api_helpers import RunningDaemon, move_to, wait_until
from ippdme_client import IppClient, error_codes, values

POSE = [5.0, -30.0, 45.0, 10.0, 60.0, -20.0]
TRIGGERS = 3


@pytest.fixture(scope="module")
def emulator_options() -> tuple[str, ...]:
    return ("--ippdme-port", "0")


@pytest.fixture(scope="module")
def port(emulated: RunningDaemon) -> int:
    server = emulated.daemon.inspection.ippdme
    assert server is not None
    return server.port


@pytest.fixture
def ipp(port: int) -> Iterator[IppClient]:
    with IppClient(port) as client:
        yield client


@pytest.fixture(scope="module")
def probes(emulated: RunningDaemon) -> None:
    with emulated.client() as http:
        for name, z, diameter in (("ball6", 98.0, 6.0), ("ball2", 120.0, 2.0)):
            body = {"name": name, "offset_mm": [0.0, 0.0, z], "ball_diameter_mm": diameter}
            assert http.post("/v1/probes", json=body).status_code in (200, 201)
        assert http.post("/v1/probes/ball6/activate").status_code == 200


def stream_triggers(ws: Any, count: int) -> list[dict[str, Any]]:
    found = []
    while len(found) < count:
        message = json.loads(ws.recv(timeout=20))
        if message["type"] == "trigger":
            found.append(message)
    return found


def trigger(http: httpx.Client) -> int:
    response = http.post("/v1/emulator/trigger")
    assert response.status_code == 200
    return response.json()["event_id"]


def assert_same_point(event: str, message: dict[str, Any], radius: float) -> None:
    x, y, z, i, j, k, r = values(event)
    assert [x, y, z] == pytest.approx([message["x_mm"], message["y_mm"], message["z_mm"]], abs=1e-6)
    assert [i, j, k] == pytest.approx(message["ijk"], abs=1e-6)
    assert r == radius


def test_a_manual_session(
    emulated: RunningDaemon, http: httpx.Client, ipp: IppClient, probes: None
) -> None:
    move_to(http, POSE)
    stream = f"{emulated.ws_url}/v1/points/stream?rate_hz=1"
    with websockets.sync.client.connect(stream) as ws:
        assert ipp.ok("StartSession()") == []
        assert ipp.ok("GetDMEVersion()") == ['DMEVersion("1.4")']
        assert ipp.ok("IsHomed()") == ["IsHomed(1)"]
        assert ipp.ok("Home()") == []
        assert ipp.ok("EnableUser()") == []
        assert ipp.ok("OnPtMeasReport(X(), Y(), Z(), IJK(), R())") == []
        ids = [trigger(http) for _ in range(TRIGGERS)]
        messages = stream_triggers(ws, TRIGGERS)
        assert [m["event_id"] for m in messages] == ids
        for message in messages:
            assert_same_point(ipp.wait_event("E0000 # PtMeas("), message, 3.0)

        latest = http.get("/v1/points/latest").json()
        here = [latest["x_mm"], latest["y_mm"], latest["z_mm"]]
        ipp.ok("OnMoveReportE(Time(0.2), X(), Y(), Z())", event=True)
        daemon = f"E{ipp.tag:04d}"
        for _ in range(2):
            assert values(ipp.wait_event(f"{daemon} # X(")) == pytest.approx(here, abs=1e-6)
        [data] = ipp.ok("Get(X(), Y(), Z(), IJK())")
        assert values(data) == pytest.approx([*here, *latest["ijk"]], abs=1e-6)

        assert ipp.ok("EnumTools()")[:2] == ['"ball2"', '"ball6"']
        assert ipp.ok('ChangeTool("ball2")') == []
        assert http.get("/v1/probes").json()["active"] == "ball2"
        assert ipp.ok("GetProp(Tool.Name(), Tool.AvrRadius())") == [
            'Tool.Name("ball2"), Tool.AvrRadius(1.000000)'
        ]
        trigger(http)
        [message] = stream_triggers(ws, 1)
        assert message["parameter_set_id"] != messages[-1]["parameter_set_id"]
        assert_same_point(ipp.wait_event("E0000 # PtMeas("), message, 1.0)

        ipp.ok("SetCsyTransformation(PartCsy, 10, 20, 30, 0, 90, 0)")
        ipp.ok("SetCoordSystem(PartCsy)")
        assert ipp.ok("GetCoordSystem()") == ["CoordSystem(PartCsy)"]
        latest = http.get("/v1/points/latest").json()
        [data] = ipp.ok("Get(X(), Y(), Z())")
        expected = [latest["y_mm"] + 10, -latest["x_mm"] + 20, latest["z_mm"] + 30]
        assert values(data) == pytest.approx(expected, abs=1e-6)

        assert ipp.transaction(f"StopDaemon({daemon})")[-1].endswith("%")
        ipp.events = [e for e in ipp.events if not e.startswith(daemon)]
        assert ipp.ok("EndSession()") == []
        trigger(http)
        stream_triggers(ws, 1)
        assert ipp.ok("StartSession()") == []  # a round trip behind the trigger
        assert not [e for e in ipp.events if "PtMeas" in e or e.startswith(daemon)]
        assert ipp.ok("IsUserEnabled()") == ["IsUserEnabled(0)"]
        ipp.ok('ChangeTool("ball6")')
        ipp.ok("EndSession()")


@pytest.mark.parametrize(
    ("raw", "code", "tagged"),
    [
        (b"hello\r\n", 1, False),
        (b"00001Home()\r\n", 2, True),
        (b"00001 Home(\r\n", 8, True),
        (b"00001 Home()\n", 7, True),
        (b"00001 Ho\xffme()\r\n", 7, True),
        (b"00001 " + b"X" * 70000 + b"\r\n", 8, False),
    ],
)
def test_malformed_lines_get_the_spec_error_and_the_connection_stays(
    ipp: IppClient, raw: bytes, code: int, tagged: bool
) -> None:
    ipp.ok("StartSession()")
    ipp.send_raw(raw)
    lines = ipp.until("00001") if tagged else [ipp.line()]
    assert error_codes(lines) == [code]
    if not tagged:
        assert lines[0].startswith("E0000 ! Error(")
    ipp.tag = 1
    assert ipp.ok("ClearAllErrors()") == []
    assert ipp.ok("IsHomed()") == ["IsHomed(1)"]


def test_motion_and_unknown_commands(ipp: IppClient) -> None:
    ipp.ok("StartSession()")
    for method, code in (
        ("GoTo(X(100), Y(0), Z(0))", 1011),
        ("PtMeas(X(1), Y(2), Z(3), IJK(0, 0, 1))", 1011),
        ("ReQualify()", 1011),
        ("Fly()", 501),
    ):
        assert error_codes(ipp.transaction(method)) == [code]
        assert error_codes(ipp.transaction("Get(X())")) == [514]
        assert ipp.ok("ClearAllErrors()") == []


def test_clients_that_vanish_mid_transaction_harm_nobody(
    emulated: RunningDaemon, http: httpx.Client, port: int, ipp: IppClient
) -> None:
    server = emulated.daemon.inspection.ippdme
    ipp.ok("StartSession()")
    ipp.ok("EnableUser()")
    with IppClient(port) as gone:
        gone.send_raw(b"00001 StartSession()\r\n00002 EnableUser()\r\n00003 ChangeTool(")
    with IppClient(port) as gone:
        gone.send_raw(b"00001 StartSession()\r\n00002 EnumTools()\r\n00003 Get(X())\r\n")
    wait_until(lambda: len(server.connections) == 1, timeout_s=20)
    trigger(http)
    assert values(ipp.wait_event("E0000 # PtMeas("))
    assert ipp.ok("IsUserEnabled()") == ["IsUserEnabled(1)"]


def test_two_clients_each_get_every_hit(http: httpx.Client, port: int) -> None:
    with IppClient(port) as one, IppClient(port) as two, IppClient(port) as idle:
        for client in (one, two, idle):
            client.ok("StartSession()")
        one.ok("EnableUser()")
        two.ok("EnableUser()")
        two.ok("OnPtMeasReport(Z(), X())")
        trigger(http)
        first = values(one.wait_event("E0000 # PtMeas("))
        second = values(two.wait_event("E0000 # PtMeas("))
        assert second == [first[2], first[0]], "each in its own report format"
        idle.ok("IsHomed()")
        assert not [e for e in idle.events if "PtMeas" in e]


def test_arm_buttons_are_key_presses(emulated: RunningDaemon, ipp: IppClient) -> None:
    ipp.ok("StartSession()")
    arm = emulated.context.emulator
    stream = f"{emulated.ws_url}/v1/points/stream?rate_hz=1"
    with websockets.sync.client.connect(stream) as ws:
        arm.press(2)  # before EnableUser: nobody listens
        arm.release(2)
        changes = 0
        while changes < 2:  # both reached the pipeline (and the I++ server) before EnableUser
            changes += json.loads(ws.recv(timeout=20))["type"] == "button"
    ipp.ok("EnableUser()")
    arm.press(1)
    assert ipp.wait_event("E0000 # KeyPress") == 'E0000 # KeyPress("Done")'
    arm.release(1)
    arm.press(2)
    assert ipp.wait_event("E0000 # KeyPress") == 'E0000 # KeyPress("Del")'
    arm.release(2)
    assert not [e for e in ipp.events if "KeyPress" in e]


def test_a_probe_activated_over_http_is_the_radius_of_the_next_hit(
    http: httpx.Client, ipp: IppClient, probes: None
) -> None:
    ipp.ok("StartSession()")
    ipp.ok("EnableUser()")
    ipp.ok("OnPtMeasReport(R())")
    for name, radius in (("ball2", 1.0), ("ball6", 3.0)):
        assert http.post(f"/v1/probes/{name}/activate").status_code == 200
        trigger(http)
        assert values(ipp.wait_event("E0000 # PtMeas(")) == [radius]


def test_a_web_page_cannot_smuggle_commands(http: httpx.Client, port: int) -> None:
    """A cross-site text/plain form POST to the I++ port: closed at the request line."""
    before = http.get("/v1/probes").json()["active"]
    with IppClient(port) as browser:
        browser.send_raw(
            b"POST / HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: text/plain\r\n\r\n"
            b'00001 StartSession()\r\n00002 ChangeTool("ball2")=\r\n'
        )
        with pytest.raises(ConnectionError):
            browser.line()
    assert http.get("/v1/probes").json()["active"] == before
