"""The per-connection protocol state machine with a fake machine: transactions, session and
error rules, events, tools, coordinate systems. Every line sent is checked against the
spec's response grammar."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ippdme_helpers import FakeMachine, assert_well_formed

from aacmm_daemon.ippdme import Hit, ProtocolSession


class Client:
    """Sends commands with increasing tags and keeps what comes back."""

    def __init__(self) -> None:
        self.machine = FakeMachine()
        self.now = 1000.0
        self.protocol = ProtocolSession(self.machine, wall_clock=lambda: self.now)
        self.tag = 0

    def send(self, method: str, *, event: bool = False) -> list[str]:
        self.tag += 1
        tag = f"E{self.tag:04d}" if event else f"{self.tag:05d}"
        lines = self.protocol.receive(f"{tag} {method}")
        assert_well_formed(lines)
        return lines

    def ok(self, method: str, *, event: bool = False) -> list[str]:
        """The data of a transaction that must succeed."""
        lines = self.send(method, event=event)
        tag = lines[0].split()[0]
        assert lines[0] == f"{tag} &" and lines[-1] == f"{tag} %", lines
        assert not any(" ! " in line for line in lines), lines
        return [line[len(tag) + 3 :] for line in lines[1:-1]]

    def error(self, method: str, *, event: bool = False) -> list[int]:
        return codes(self.send(method, event=event))


def codes(lines: list[str]) -> list[int]:
    return [int(line.split("Error(")[1].split(",")[1]) for line in lines if " ! " in line]


@pytest.fixture
def client() -> Client:
    c = Client()
    c.ok("StartSession()")
    return c


def test_only_start_and_end_session_outside_a_session() -> None:
    c = Client()
    assert c.error("Get(X())") == [8]
    assert c.error("EndSession(2)") == [502]
    assert c.ok("EndSession()") == []
    assert c.ok("StartSession()") == []
    assert c.error("StartSession()") == [8]


def test_version_machine_class_and_homing(client: Client) -> None:
    assert client.ok("GetDMEVersion()") == ['DMEVersion("1.4")']
    assert client.ok("GetMachineClass()") == ["GetMachineClass(CartCMM)"]
    assert client.ok("IsHomed()") == ["IsHomed(1)"]
    assert client.ok("Home()") == []


def test_an_error_of_severity_two_blocks_until_clear_all_errors(client: Client) -> None:
    assert client.error("GoTo(X(100))") == [1011]
    assert client.ok("GetErrStatusE()", event=True) == ["ErrStatus(1)"]
    assert client.error("Get(X())") == [514]
    assert client.ok("ClearAllErrors()") == []
    assert client.ok("GetErrStatusE()", event=True) == ["ErrStatus(0)"]
    assert client.ok("Get(X())") == ["X(100.000000)"]


def test_a_warning_does_not_block(client: Client) -> None:
    assert client.error("SetProp(Tool.PtMeasPar.Speed(1e6))") == [504]
    assert client.ok("GetProp(Tool.PtMeasPar.Speed())") == ["Tool.PtMeasPar.Speed(100.000000)"]
    assert client.error("StopAllDaemons()") == [512]
    assert client.ok("GetErrStatusE()", event=True) == ["ErrStatus(0)"]


def test_abort_then_only_clear_all_errors(client: Client) -> None:
    assert client.ok("AbortE()", event=True) == []
    assert client.error("IsHomed()") == [514]
    assert client.ok("ClearAllErrors()") == []
    assert client.ok("IsHomed()") == ["IsHomed(1)"]


@pytest.mark.parametrize(
    ("method", "code"),
    [
        ("Bogus()", 501),
        ("CZ.VendorExtension(1)", 501),
        ("PtMeas(X(1), Y(2), Z(3), IJK(0, 0, 1))", 1011),
        ("AlignTool(0, 0, 1, 0)", 1011),
        ("ScanOnLine(0, 0, 0, 1, 0, 0, 0, 0, 1, 0.1)", 1011),
        ("Get(Q())", 510),
        ("Get(X(), X())", 509),
        ("Get()", 502),
        ("OnPtMeasReport()", 502),
        ("OnPtMeasReport(X(), Tool.A())", 510),
        ('ChangeTool("nonesuch")', 1502),
        ('FindTool("nonesuch")', 1502),
        ("SetCoordSystem(Bogus)", 509),
        ("SetCoordSystem(JogMoveCsy)", 506),
        ("SetCsyTransformation(PartCsy, 0, 0, 0, 200, 0, 0)", 1007),
        ("SetCsyTransformation(MachineCsy, 0, 0, 0, 0, 0, 0)", 509),
        ("StopDaemon(E0999)", 513),
        ("SetProp(Tool.AvrRadius(2))", 509),
        ("SetProp(Tool.PtMeasPar.Speed.Max(2))", 509),
        ("GetProp(Tool.Nonesuch())", 510),
        ("Home(1)", 502),
    ],
)
def test_errors_of_the_spec(client: Client, method: str, code: int) -> None:
    assert client.error(method) == [code]
    assert client.ok("ClearAllErrors()") == []


def test_malformed_line_answers_and_keeps_the_session(client: Client) -> None:
    lines = client.protocol.receive("hello")
    assert_well_formed(lines)
    assert codes(lines) == [1] and lines[0].startswith("E0000 !")
    lines = client.protocol.receive("00077 Get(X()")
    assert lines[0] == "00077 &" and codes(lines) == [8] and lines[-1] == "00077 %"
    client.ok("ClearAllErrors()")
    assert client.ok("Get(Y())") == ["Y(200.000000)"]


def test_manual_hits_follow_the_last_report_format(client: Client) -> None:
    hit = Hit((1.0, 2.0, 3.0), (0.0, 0.6, 0.8))
    assert client.protocol.hit(hit, 1.5, client.now, False) == [], "user not enabled"
    client.ok("EnableUser()")
    assert client.protocol.hit(hit, 1.5, client.now, False) == [
        "E0000 # PtMeas(X(1.000000), Y(2.000000), Z(3.000000))"
    ]
    client.ok("OnPtMeasReport(IJK(), R(), X(), Q(), ER())")
    [line] = client.protocol.hit(hit, 1.5, client.now, False)
    assert line == (
        "E0000 # PtMeas(IJK(0.000000, 0.600000, 0.800000), R(1.500000), X(1.000000), Q(0), "
        "ER(1.500000))"
    )
    assert_well_formed([line])
    client.ok("DisableUser()")
    assert client.protocol.hit(hit, 1.5, client.now, False) == []


def test_a_replayed_trigger_from_before_enable_user_is_not_invented(client: Client) -> None:
    client.ok("EnableUser()")
    hit = Hit((1.0, 2.0, 3.0), (0.0, 0.0, 1.0))
    assert client.protocol.hit(hit, 1.0, client.now - 5.0, True) == []
    assert len(client.protocol.hit(hit, 1.0, client.now + 0.1, True)) == 1
    assert len(client.protocol.hit(hit, 1.0, client.now - 5.0, False)) == 1


def test_end_session_stops_daemons_and_events(client: Client) -> None:
    client.ok("EnableUser()")
    client.ok("OnMoveReportE(Time(1), X())", event=True)
    client.ok("EndSession()")
    hit = Hit((1.0, 2.0, 3.0), (0.0, 0.0, 1.0))
    assert client.protocol.hit(hit, 1.0, client.now, False) == []
    assert client.protocol.moved(hit, 5.0) == []
    client.ok("StartSession()")
    assert client.ok("IsUserEnabled()") == ["IsUserEnabled(0)"]


def test_move_reports_by_time_and_distance_at_most_ten_per_second(client: Client) -> None:
    client.ok("OnMoveReportE(Time(1.0), Dis(5), X(), Z())", event=True)
    tag = f"E{client.tag:04d}"
    assert client.error("OnMoveReportE(Time(1.0), X())", event=True) == [515]
    client.ok("ClearAllErrors()")
    at = Hit((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    far = Hit((0.0, 0.0, 6.0), (0.0, 0.0, 1.0))
    moved = client.protocol.moved
    assert moved(at, 10.0) == [f"{tag} # X(0.000000), Z(0.000000)"]
    assert moved(at, 10.5) == [], "neither the interval nor the distance"
    assert moved(far, 10.05) == [], "more than 10 per second"
    assert moved(far, 10.6) == [f"{tag} # X(0.000000), Z(6.000000)"], "moved more than Dis"
    assert moved(far, 11.6) == [f"{tag} # X(0.000000), Z(6.000000)"], "Time elapsed"
    client.ok("SetCsyTransformation(PartCsy, 1, 0, 0, 0, 0, 0)")
    client.ok("SetCoordSystem(PartCsy)")
    assert moved(far, 11.8) == [f"{tag} # X(1.000000), Z(6.000000)"], "a virtual move"
    client.ok(f"StopDaemon({tag})")
    assert moved(far, 20.0) == []
    assert client.error("OnMoveReportE(Time(0.01), X())", event=True) == [504]  # clamped


def test_tools_from_the_library(client: Client) -> None:
    assert client.ok("EnumTools()") == ['"ball3"', '"ball6"']
    assert client.ok("GetProp(Tool.Name(), Tool.AvrRadius())") == [
        'Tool.Name("ball3"), Tool.AvrRadius(1.500000)'
    ]
    client.ok('FindTool("ball6")')
    assert client.ok("GetProp(FoundTool.Name(), FoundTool.AvrRadius())") == [
        'FoundTool.Name("ball6"), FoundTool.AvrRadius(3.000000)'
    ]
    client.ok("SetProp(Tool.PtMeasPar.Approach(4))")
    assert client.ok("GetProp(Tool.PtMeasPar.Approach())") == ["Tool.PtMeasPar.Approach(4.000000)"]
    client.ok('ChangeTool("ball6")')
    assert client.machine.active.name == "ball6"
    assert client.ok("GetProp(Tool.Name())") == ['Tool.Name("ball6")']
    client.ok('ChangeTool("ball3")')
    assert client.ok("GetProp(Tool.PtMeasPar.Approach())") == [
        "Tool.PtMeasPar.Approach(2.000000)"
    ], "Act returns to Def when the tool changes"
    assert client.ok('GetChangeToolAction("ball6")') == [
        "ChangeToolAction(MoveMan, X(100.000000), Y(200.000000), Z(300.000000))"
    ]
    assert client.ok("EnumProp(Tool.PtMeasPar())")[0] == '"Speed", "Number"'
    assert '"Approach.Def", "Number"' in client.ok("EnumAllProp(Tool.PtMeasPar())")
    assert client.ok("GetErrorInfo(513)") == ['"Daemon does not exist"']
    assert client.ok("GetProp(Tool.Alignment(), Tool.Id())") == [
        'Tool.Alignment(0.000000, 0.000000, 1.000000), Tool.Id("ball3")'
    ]
    assert client.error("GetProp(FoundTool.Alignment())") == [509]


def _euler(theta: float, psi: float, phi: float) -> np.ndarray:
    """R(phi) R(theta) R(psi) of 6.3.3, written out from the spec's three matrices."""

    def about_z(a: float) -> np.ndarray:
        c, s = math.cos(math.radians(a)), math.sin(math.radians(a))
        return np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])

    c, s = math.cos(math.radians(theta)), math.sin(math.radians(theta))
    about_x = np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
    return about_z(phi) @ about_x @ about_z(psi)


def test_coordinate_systems_chain(client: Client) -> None:
    assert client.ok("GetCoordSystem()") == ["CoordSystem(MachineCsy)"]
    client.ok("SetCsyTransformation(MoveableMachineCsy, 5, -5, 10, 30, 400, -20)")
    client.ok("SetCsyTransformation(PartCsy, 1, 2, 3, 90, 45, 10)")
    assert client.ok("GetCsyTransformation(MoveableMachineCsy)") == [
        "GetCsyTransformation(5.000000, -5.000000, 10.000000, 30.000000, 40.000000, 340.000000)"
    ]
    client.ok("SetCoordSystem(PartCsy)")
    assert client.ok("GetCoordSystem()") == ["CoordSystem(PartCsy)"]
    p = np.array([100.0, 200.0, 300.0])
    moveable = _euler(30, 40, 340) @ p + [5, -5, 10]
    part = _euler(90, 45, 10) @ moveable + [1, 2, 3]
    [line] = client.ok("Get(X(), Y(), Z(), IJK())")
    values = [float(v.strip(" XYZIJK()")) for v in line.split(",")]
    assert values[:3] == pytest.approx(part.tolist(), abs=1e-6)
    direction = _euler(90, 45, 10) @ _euler(30, 40, 340) @ np.array([0.0, 0.0, 1.0])
    assert values[3:] == pytest.approx(direction.tolist(), abs=1e-6)
    client.ok("EndSession()")
    client.ok("StartSession()")
    assert client.ok("GetCoordSystem()") == ["CoordSystem(PartCsy)"], "kept across sessions"


def test_no_live_point_is_a_controller_failure(client: Client) -> None:
    client.machine.hit = None
    assert client.error("Get(X())") == [503]


def test_a_fault_inside_the_server_is_an_error_response(client: Client) -> None:
    client.machine.hit = Hit((float("nan"), 0.0, 0.0), (0.0, 0.0, 1.0))
    assert client.error("Get(X())") == [511]
    client.ok("ClearAllErrors()")
    client.ok("EnableUser()")
    assert codes(client.protocol.hit(client.machine.hit, 1.0, client.now, False)) == [511]


def test_key_presses_only_while_the_user_is_enabled(client: Client) -> None:
    assert client.protocol.key_press("Done") == []
    client.ok("EnableUser()")
    lines = client.protocol.key_press("Done")
    assert lines == ['E0000 # KeyPress("Done")']
    assert_well_formed(lines)
