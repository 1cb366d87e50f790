"""CommandChannel (SPEC section 9 rules 1, 2, 7) and EventRecovery (section 11.3), no I/O."""

from __future__ import annotations

import pytest

from aacmm_daemon.driver.commands import CommandChannel
from aacmm_daemon.driver.events import RESEND_COUNT, EventLedger
from aacmm_daemon.driver.recovery import EventRecovery
from firmware_protocol import (
    Ack,
    Clock,
    GetClock,
    Identify,
    IdentifyReply,
    MessageType,
    Nak,
    NakError,
    Ping,
    ResendEvents,
    StreamDecoder,
)

IDENTITY = IdentifyReply(1, 0, (1, 0, 0), 1000, 1_000_000, 7, "SN", (1 << 24,) * 6)


class Wire:
    """What the host wrote, decoded, and a clock the test moves by hand."""

    def __init__(self) -> None:
        self.t = 10.0
        self.decoder = StreamDecoder()
        self.sent: list[tuple[int, int]] = []

    def write(self, data: bytes) -> None:
        self.sent += [(f.seq, int(f.message.TYPE)) for f in self.decoder.feed(data)]

    def channel(self) -> CommandChannel:
        return CommandChannel(self.write, lambda: self.t)


def test_an_unanswered_command_is_sent_again_with_a_new_seq_then_given_up() -> None:
    wire = Wire()
    commands = wire.channel()
    pending = commands.send(Ping(), 0.2)
    for _ in range(4):
        wire.t += 0.25
        commands.expire(wire.t)
    assert wire.sent == [(0, 0x85), (1, 0x85), (2, 0x85)], "3 attempts, each a new frame"
    assert pending.failed and not commands.outstanding and commands.retries == 2
    assert "PING was not answered (3 attempts)" in pending.describe()


def test_a_late_answer_to_an_earlier_attempt_is_accepted() -> None:
    wire = Wire()
    commands = wire.channel()
    pending = commands.send(GetClock(), 0.2)
    wire.t += 0.25
    commands.expire(wire.t)
    commands.handle(Clock(0, 123_456), wire.t + 0.001)  # the first attempt's answer, late
    commands.handle(Ack(0, MessageType.GET_CLOCK), wire.t + 0.001)
    assert pending.acked and pending.reply == Clock(0, 123_456)
    assert pending.sent_at == 10.0, "the round trip is that of the attempt that was answered"
    commands.handle(Ack(1, MessageType.GET_CLOCK), wire.t + 0.002)  # the retry's answer
    assert commands.unmatched == 1 and not commands.outstanding


def test_answers_of_another_type_or_seq_are_ignored() -> None:
    wire = Wire()
    commands = wire.channel()
    pending = commands.send(Identify(), 0.2)
    commands.handle(Ack(0, MessageType.PING), wire.t)
    commands.handle(Ack(9, MessageType.IDENTIFY), wire.t)
    commands.handle(Clock(0, 5), wire.t)
    assert not pending.done and commands.unmatched == 3
    commands.handle(IDENTITY, wire.t)
    commands.handle(Nak(0, MessageType.IDENTIFY, NakError.NOT_ALLOWED), wire.t)
    assert pending.nak_error == NakError.NOT_ALLOWED and pending.reply == IDENTITY
    assert pending.describe() == "IDENTIFY was refused (not allowed)"


def test_one_command_at_a_time_and_replays_restart_the_timer() -> None:
    wire = Wire()
    commands = wire.channel()
    commands.send(ResendEvents(1, RESEND_COUNT), 0.2)
    with pytest.raises(RuntimeError, match="rule 1"):
        commands.send(Ping(), 0.2)
    for _ in range(10):  # a long replay: each event received restarts the 200 ms
        wire.t += 0.15
        commands.touch(wire.t)
        commands.expire(wire.t)
    assert wire.sent == [(0, 0x86)] and commands.outstanding


def answer(recovery: EventRecovery, ack: bool, now: float) -> None:
    pending = recovery.outstanding
    pending.answer = Ack(pending.seq, 0x86) if ack else Nak(pending.seq, 0x86, NakError.EVENT_GONE)
    pending.done = True
    recovery.answered(pending, now)


def test_the_replay_of_the_last_id_of_a_range_asks_on_from_the_next_id() -> None:
    wire = Wire()
    commands = wire.channel()
    ledger = EventLedger({("A", 7): 9})
    recovery = EventRecovery(ledger, ("A", 7))
    recovery.ask(ledger.connected(("A", 7)), RESEND_COUNT, wire.t)
    request = recovery.due(wire.t)
    assert request == ResendEvents(10, RESEND_COUNT)
    recovery.sent(commands.send(request, 0.2))
    recovery.replayed(10 + RESEND_COUNT - 2, wire.t)
    assert recovery.due(wire.t) is None, "one RESEND_EVENTS outstanding at most"
    recovery.replayed(10 + RESEND_COUNT - 1, wire.t)
    answer(recovery, True, wire.t)
    assert recovery.due(wire.t) == ResendEvents(10 + RESEND_COUNT, RESEND_COUNT)


def test_requests_merge_and_a_request_that_gets_no_further_backs_off() -> None:
    ledger = EventLedger({("A", 7): 1})
    ledger.accept(("A", 7), 5, 0)
    recovery = EventRecovery(ledger, ("A", 7))
    recovery.ask(4, 1, 0.0)
    recovery.ask(2, RESEND_COUNT, 0.0, delay_s=0.5)
    request = recovery.due(0.0)
    assert request == ResendEvents(2, RESEND_COUNT), "the lowest id, the widest range, at once"
    wire = Wire()
    recovery.sent(wire.channel().send(request, 0.2))
    answer(recovery, True, 1.0)  # acknowledged, but 2..4 never came (lost on the line again)
    assert recovery.due(1.0) is None and recovery.due(1.25) == ResendEvents(2, RESEND_COUNT)
