"""The host protocol core on its own: scripted device frames, a moved clock, no port, no thread.

Every test runs in microseconds of real time whatever the load of the machine: time is what
the test says it is, and the device is a script that answers the frames the core writes.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
import pytest

from aacmm_daemon.driver import (
    CompensationModel,
    EventLedger,
    HandshakeError,
    HostProtocol,
    IncompatibleDeviceError,
    LinkState,
    LinkTiming,
    StaleLinkError,
)
from aacmm_daemon.driver.effects import (
    Contact,
    Effect,
    LinkFailed,
    PointsReady,
    StateChanged,
    TriggerReady,
    Write,
)
from aacmm_daemon.driver.statistics import Counters
from firmware_protocol import (
    Ack,
    Clock,
    DeviceMessage,
    Flag,
    GetClock,
    Identify,
    IdentifyReply,
    Nak,
    NakError,
    Ping,
    ProbeEvent,
    ResendEvents,
    Sample,
    StartStream,
    Status,
    StopStream,
    StreamDecoder,
    encode,
)

CPR = (1 << 20,) * 6
COUNTS = (0, 1 << 18, 1 << 19, 3 << 18, 12345, 1)


class ScriptedArm:
    """The device side as a script: a clock moved by the test, an answer for each command."""

    def __init__(
        self, clock_hz: int = 1_000_000, major: int = 1, serial: str = "SCRIPT-1", boot_id: int = 7
    ) -> None:
        self.clock_hz = clock_hz
        self.identity = IdentifyReply(major, 1, (1, 0, 0), 1000, clock_hz, boot_id, serial, CPR)
        self.ticks_at_zero = 5 * 2**32 + 1000  # the device clock at host instant 0
        self.heard = StreamDecoder()
        self.commands: list[object] = []
        self.deaf = False
        self.fault = 0
        self._seq = 0

    def ticks(self, t: float) -> int:
        return self.ticks_at_zero + round(t * self.clock_hz)

    def frame(self, message: DeviceMessage) -> bytes:
        data = encode(message, self._seq)
        self._seq = (self._seq + 1) & 0xFF
        return data

    def answer(self, data: bytes, t: float) -> bytes:
        """The device's answer to bytes the host wrote at host instant ``t``."""
        out = b""
        for frame in self.heard.feed(data):
            command = frame.message
            self.commands.append(command)
            if self.deaf:
                continue
            if isinstance(command, Identify):
                out += self.frame(self.identity)
            elif isinstance(command, GetClock):
                out += self.frame(Clock(frame.seq, self.ticks(t)))
            if isinstance(command, StartStream) and self.fault:
                out += self.frame(Nak(frame.seq, command.TYPE, NakError.NOT_ALLOWED))
                out += self.frame(Status(0, 0, self.fault, 0))
            elif isinstance(command, ResendEvents):
                out += self.frame(Ack(frame.seq, command.TYPE))
            else:
                out += self.frame(Ack(frame.seq, command.TYPE))
        return out

    def sample(self, t: float) -> bytes:
        return self.frame(Sample(self.ticks(t) & 0xFFFFFFFF, COUNTS, 0))


class Host:
    """A protocol object wired to a scripted arm; ``now`` is the test's clock."""

    def __init__(self, arm: ScriptedArm, ledger: EventLedger | None = None, **timing: object):
        timing.setdefault("pace_s", 0.0)  # every read decoded at once, unless a test paces
        self.arm = arm
        self.now = 0.0
        self.ledger = EventLedger() if ledger is None else ledger
        self.protocol = HostProtocol(
            CompensationModel(), self.ledger, Counters(), LinkTiming(**timing), "script"
        )
        self.effects: list[Effect] = []

    def apply(self, effects: Iterable[Effect]) -> None:
        """Keep every effect; the device answers what was written, at once."""
        answers = b""
        for effect in effects:
            self.effects.append(effect)
            if isinstance(effect, Write):
                answers += self.arm.answer(effect.data, self.now)
        if answers:
            self.feed(answers)

    def feed(self, data: bytes) -> None:
        self.apply(self.protocol.data_received(data, self.now))

    def start(self, stop_first: bool = True) -> None:
        self.apply(self.protocol.start(self.now, stop_first=stop_first))

    def advance(self, seconds: float, sample_hz: float = 0.0) -> None:
        """Move the clock; the arm streams at ``sample_hz`` meanwhile; timers fire when due."""
        end = self.now + seconds
        next_sample = self.now if sample_hz else float("inf")
        while self.now < end and not self.protocol.ended:
            step = min(end, self.protocol.deadline, next_sample)
            self.now = max(self.now, step)
            if self.now >= next_sample:
                self.feed(self.arm.sample(self.now))
                next_sample += 1 / sample_hz
            else:
                self.apply(self.protocol.timer(self.now))
            if step == end:
                break

    def of(self, kind: type) -> list:
        return [e for e in self.effects if isinstance(e, kind)]

    def sent(self) -> list[type]:
        return [type(c) for c in self.arm.commands]


def streaming(arm: ScriptedArm | None = None, **kwargs: object) -> Host:
    host = Host(ScriptedArm() if arm is None else arm, **kwargs)
    host.start()
    assert host.protocol.phase.value == "running", host.effects
    return host


def test_the_connection_procedure_is_driven_by_the_answers_alone() -> None:
    host = streaming()
    assert host.sent() == [StopStream, Identify, *[GetClock] * 8, StartStream]
    assert [e.state for e in host.of(StateChanged)] == [LinkState.HANDSHAKE, LinkState.STREAMING]
    [contact] = host.of(Contact)
    assert (contact.serial, contact.boot_id, contact.t0_ticks) == ("SCRIPT-1", 7, host.arm.ticks(0))


def test_samples_become_points_dated_on_the_device_clock() -> None:
    host = streaming()
    host.advance(0.05, sample_hz=1000)
    batches = [e.batch for e in host.of(PointsReady)]
    times = np.concatenate([b.device_time_us for b in batches])
    assert len(times) >= 45 and set(np.diff(times)) == {1000}
    assert times[0] == host.arm.ticks(0)  # 1 MHz: microseconds are ticks
    host_time = np.concatenate([b.host_time for b in batches])
    np.testing.assert_allclose(host_time, (times - host.arm.ticks_at_zero) / 1e6, atol=1e-6)


def test_an_unanswered_command_is_retried_with_a_new_seq_then_fails_the_handshake() -> None:
    arm = ScriptedArm()
    arm.deaf = True
    host = Host(arm)
    host.start()
    host.advance(1.0)
    seqs = [StreamDecoder().feed(e.data)[0].seq for e in host.of(Write)]
    assert host.sent() == [StopStream] * 3 and seqs == [0, 1, 2]
    [failed] = host.of(LinkFailed)
    assert isinstance(failed.error, HandshakeError) and "3 attempts" in str(failed.error)


def test_silence_while_streaming_makes_the_link_stale() -> None:
    host = streaming(stale_timeout_s=0.3)
    host.advance(0.2, sample_hz=100)
    assert not host.of(LinkFailed)
    host.arm.deaf = True  # the cable is pulled: no SAMPLE, no answer
    host.advance(1.0)
    [failed] = host.of(LinkFailed)
    assert isinstance(failed.error, StaleLinkError) and "limit 0.30 s" in str(failed.error)


def test_an_arm_at_fault_is_kept_alive_with_pings_and_restarted() -> None:
    arm = ScriptedArm()
    arm.fault = 5
    host = streaming(arm, stale_timeout_s=0.4)
    assert host.of(StateChanged)[-1].state is LinkState.IDLE
    host.advance(5.0)  # after the first 3 s, clock queries come only once a second
    assert not host.of(LinkFailed), "answered PINGs keep an idle link alive"
    assert host.sent().count(Ping) >= 5
    arm.fault = 0
    host.advance(1.5)  # START_STREAM is tried again every second
    assert host.of(StateChanged)[-1].state is LinkState.STREAMING


def test_a_device_of_another_major_gets_nothing_but_identify() -> None:
    host = Host(ScriptedArm(major=2))
    host.start()
    [failed] = host.of(LinkFailed)
    assert isinstance(failed.error, IncompatibleDeviceError) and "2.1" in str(failed.error)
    again = Host(ScriptedArm(major=2))
    again.start(stop_first=False)
    assert again.sent() == [Identify]
    replaced = Host(ScriptedArm())  # F2: a 1.x arm in its place
    replaced.start(stop_first=False)
    assert replaced.sent()[:3] == [Identify, StopStream, GetClock]
    assert replaced.protocol.phase.value == "running"


def test_a_seq_gap_asks_for_the_events_after_the_last_one_delivered() -> None:
    arm = ScriptedArm()
    host = streaming(arm, ledger=EventLedger({("SCRIPT-1", 7): (arm.ticks(0) - 10, 3)}))
    assert host.sent()[-1] is ResendEvents  # a known boot: what it fired while we were away
    host.advance(0.01, sample_hz=1000)
    arm.frame(Sample(0, COUNTS, 0))  # lost on the line: a SEQ value the host never sees
    host.advance(0.05, sample_hz=1000)
    assert host.sent().count(ResendEvents) == 2
    resend = [c for c in arm.commands if isinstance(c, ResendEvents)][-1]
    assert (resend.first_event_id, resend.count) == (4, 65535)


def test_probe_events_are_owned_from_first_contact_and_delivered_once() -> None:
    arm = ScriptedArm()
    host = Host(arm)
    early = arm.frame(ProbeEvent(1, arm.ticks(-1.0) & 0xFFFFFFFF, COUNTS, Flag.PROBE_CONTACT))
    host.start()
    host.feed(early)  # latched before first contact: nobody's
    live = [
        arm.frame(ProbeEvent(i, arm.ticks(0.01 * i) & 0xFFFFFFFF, COUNTS, Flag.PROBE_CONTACT))
        for i in (2, 3, 3)
    ]
    host.now = 0.05
    host.feed(b"".join(live))
    events = [e.event for e in host.of(TriggerReady)]
    assert [e.event_id for e in events] == [2, 3] and host.ledger.duplicates == 1
    assert {(e.serial, e.boot_id) for e in events} == {("SCRIPT-1", 7)}
    assert [e.point.device_time_us for e in events] == [arm.ticks(0.02), arm.ticks(0.03)]


@pytest.mark.parametrize("clock_hz", [1_000_000, 2**32 - 1])
def test_a_slow_stream_is_dated_in_the_right_wrap_at_any_clock_rate(clock_hz: int) -> None:
    """F3: a 1 Hz stream from a 4.29 GHz clock: samples more than 2^31 ticks apart."""
    arm = ScriptedArm(clock_hz=clock_hz)
    host = streaming(arm, rate_hz=1, stale_timeout_s=5.0)
    batches: Callable[[], list] = lambda: [e.batch for e in host.of(PointsReady)]  # noqa: E731
    host.advance(10.0, sample_hz=1.0)
    ticks = np.concatenate([b.device_time_us for b in batches()])
    assert len(ticks) >= 9
    expected = [round(arm.ticks(k) * 1e6 / clock_hz) for k in range(len(ticks))]
    assert ticks.tolist() == expected


def test_paced_reads_are_decoded_together_and_none_is_lost() -> None:
    host = streaming(pace_s=0.002)
    host.advance(0.1, sample_hz=1000)
    host.advance(0.01)  # no read: the timer decodes what is held, on time
    batches = [e.batch for e in host.of(PointsReady)]
    times = np.concatenate([b.device_time_us for b in batches])
    assert set(np.diff(times)) == {1000} and len(times) >= 95
    assert len(batches) <= len(times) // 2  # about one batch per pace interval, not per read
    assert not host.protocol.stream.holding
    np.testing.assert_allclose(
        np.concatenate([b.host_time for b in batches]),
        (times - host.arm.ticks_at_zero) / 1e6,
        atol=1e-6,
    )


def test_reads_held_when_the_connection_ends_are_published_not_dropped() -> None:
    host = streaming(pace_s=0.002)
    host.advance(0.02, sample_hz=1000)
    host.feed(host.arm.sample(host.now))  # held: the next decode is due in 2 ms
    assert host.protocol.stream.holding
    host.apply(host.protocol.close())
    times = np.concatenate([e.batch.device_time_us for e in host.of(PointsReady)])
    assert times[-1] == round(host.arm.ticks(host.now) * 1e6 / host.arm.clock_hz)
    assert not host.protocol.stream.holding


def test_pacing_never_holds_the_answer_to_a_command() -> None:
    host = streaming(pace_s=0.002)
    host.advance(1.0, sample_hz=1000)  # clock queries every 50 ms meanwhile
    pairs = host.protocol.measurement.clock_sync._pairs
    assert len(pairs) > 8 + 10
    assert {rtt for _, _, rtt in pairs} == {0.0}  # each reply timed by the read that brought it


def test_pacing_never_holds_a_probe_trigger() -> None:
    host = streaming(pace_s=0.002)
    host.advance(0.05, sample_hz=1000)
    arm = host.arm
    before = len(host.of(TriggerReady))
    latched = arm.ticks(host.now) & 0xFFFFFFFF
    host.feed(arm.sample(host.now) + arm.frame(ProbeEvent(1, latched, COUNTS, Flag.PROBE_CONTACT)))
    assert len(host.of(TriggerReady)) == before + 1  # announced by the read that brought it
