"""EventLedger: exactly-once delivery per (boot_id, event_id), first contact, what to re-request."""

from __future__ import annotations

import logging

import pytest

from aacmm_daemon.driver import EventLedger
from aacmm_daemon.driver.events import PLACE_COUNT, RESEND_COUNT

T0 = 1_000_000
"""First contact in these tests; an event's ticks are T0 + 10 * id unless it predates T0."""


def met(boot_id: int = 1, ledger: EventLedger | None = None) -> EventLedger:
    """A ledger that has just met boot ``boot_id`` of arm "A" for the first time, at T0."""
    ledger = EventLedger() if ledger is None else ledger
    assert ledger.connected(("A", boot_id)) is None, "no RESEND_EVENTS for a first-met boot"
    ledger.contact(("A", boot_id), T0)
    return ledger


def owned(ledger: EventLedger, event_id: int, boot_id: int = 1) -> tuple[bool, bool]:
    return ledger.accept(("A", boot_id), event_id, T0 + 10 * event_id)


def early(ledger: EventLedger, event_id: int, boot_id: int = 1) -> tuple[bool, bool]:
    return ledger.accept(("A", boot_id), event_id, T0 - 1000 + event_id)


def test_in_order_events_are_delivered_once() -> None:
    ledger = met()
    assert [owned(ledger, i) for i in (1, 2, 3)] == [(True, False)] * 3
    assert owned(ledger, 2) == (False, False)
    assert ledger.duplicates == 1 and ledger.wanted(("A", 1)) is None


def test_a_gap_is_wanted_until_filled_by_replays() -> None:
    ledger = met()
    owned(ledger, 1)
    assert owned(ledger, 5) == (True, True)
    assert ledger.wanted(("A", 1)) == (2, RESEND_COUNT)
    assert owned(ledger, 3) == (True, False)
    assert owned(ledger, 5) == (False, False)
    assert ledger.wanted(("A", 1)) == (2, RESEND_COUNT)
    owned(ledger, 2)
    owned(ledger, 4)
    assert ledger.wanted(("A", 1)) is None and ledger.duplicates == 1


def test_reconnect_to_the_same_boot_asks_for_what_follows() -> None:
    ledger = met()
    owned(ledger, 1)
    owned(ledger, 2)
    assert ledger.connected(("A", 1)) == 3
    owned(ledger, 6)
    assert ledger.connected(("A", 1)) == 3


def test_a_seeded_ledger_does_not_replay_what_was_stored() -> None:
    ledger = EventLedger({("A", 7): 40})
    assert ledger.connected(("A", 7)) == 41, "a boot from the store is known: its T0 is in the past"
    ledger.contact(("A", 7), T0)  # ... so its first CLOCK of this run is not first contact
    assert ledger.accept(("A", 7), 12, 0) == (False, False)
    assert ledger.accept(("A", 7), 41, 0) == (True, False), (
        "every id after the stored ones is owned"
    )
    assert ledger.accept(("A", 7), 43, 0) == (True, True) and ledger.wanted(("A", 7)) == (
        42,
        RESEND_COUNT,
    )


def test_missing_events_of_a_rebooted_arm_are_lost(caplog: pytest.LogCaptureFixture) -> None:
    ledger = met()
    owned(ledger, 1)
    owned(ledger, 4)
    with caplog.at_level(logging.ERROR):
        assert ledger.connected(("A", 2)) is None
    assert ledger.lost == 2
    assert "never received" in caplog.text and "2, 3" in caplog.text


def test_event_gone_loses_only_what_lies_below_the_oldest_replay() -> None:
    ledger = met()
    owned(ledger, 1)
    owned(ledger, 11)
    assert ledger.gone(("A", 1), 2, RESEND_COUNT, oldest_held=7) == 5
    assert ledger.wanted(("A", 1)) == (7, RESEND_COUNT)
    assert ledger.gone(("A", 1), 7, RESEND_COUNT, oldest_held=None) == 4
    assert ledger.wanted(("A", 1)) is None and ledger.lost == 9
    assert ledger.gone(("A", 99), 1, RESEND_COUNT, None) == 0


def test_events_latched_before_first_contact_are_nobodys(
    caplog: pytest.LogCaptureFixture,
) -> None:
    ledger = met()
    with caplog.at_level(logging.ERROR):
        assert early(ledger, 1) == (False, False)
        assert early(ledger, 2) == (False, False)
        assert owned(ledger, 7) == (True, False), "ids 3..6 were never this host's to miss"
        assert ledger.wanted(("A", 1)) is None
        assert ledger.connected(("A", 2)) is None
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert ledger.lost == 0 and ledger.not_owned == 2 and errors == []
    assert early(ledger, 5) == (False, False), "a late replay from before T0 is dropped too"


def test_a_first_met_boot_marks_no_ids_below_its_first_owned_event() -> None:
    ledger = met()
    assert owned(ledger, 500) == (True, False)
    assert ledger.wanted(("A", 1)) is None
    assert owned(ledger, 499) == (False, False), "499 predates T0: it came before 500 live"
    assert ledger.connected(("A", 1)) == 501


def test_a_seq_gap_before_any_event_asks_nothing_then_places_the_first_owned_one() -> None:
    ledger = met()
    assert ledger.frames_lost(("A", 1)) is None, (
        "asking from id 1 would replay every event before T0"
    )
    assert owned(ledger, 300) == (True, True), "300 may not be the first owned event"
    assert ledger.wanted(("A", 1)) == (300 - PLACE_COUNT, PLACE_COUNT)
    for i in range(300 - PLACE_COUNT, 298):
        assert early(ledger, i) == (False, False)
    assert owned(ledger, 298) == (True, True), "298 is owned, so 299 is: missing until it comes"
    assert owned(ledger, 299) == (True, False)
    assert ledger.wanted(("A", 1)) is None and ledger.lost == 0


def test_unplaced_ids_gone_from_the_ring_are_lost_with_a_note(
    caplog: pytest.LogCaptureFixture,
) -> None:
    ledger = met()
    ledger.frames_lost(("A", 1))
    owned(ledger, 40)
    first, count = ledger.wanted(("A", 1))
    owned(ledger, 39)  # the only one the ring still holds: 1..38 cannot be placed
    with caplog.at_level(logging.ERROR):
        assert ledger.gone(("A", 1), first, count, oldest_held=39) == 38
    assert "may predate T0" in caplog.text and ledger.wanted(("A", 1)) is None


def test_a_reconnect_before_any_owned_event_asks_from_the_last_one_known_not_owned() -> None:
    ledger = met()
    early(ledger, 9)
    assert ledger.connected(("A", 1)) == 10
    fresh = met(boot_id=3)
    assert fresh.connected(("A", 3)) == 1, (
        "nothing known: ask for everything, judge replays by time"
    )
    early(fresh, 4, boot_id=3)
    assert owned(fresh, 6, boot_id=3) == (True, True)
    assert fresh.wanted(("A", 3)) == (5, 1)


def test_no_request_past_the_last_id_a_boot_can_have() -> None:
    ledger = EventLedger({("A", 5): 0xFFFFFFFF})
    assert ledger.connected(("A", 5)) is None
    assert ledger.frames_lost(("A", 5)) is None


def test_a_restart_seeded_with_t0_alone_asks_from_id_1_and_drops_what_predates_it(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """SPEC 11.2: the durable record of a boot with nothing delivered yet is its T0."""
    ledger = EventLedger({("A", 1): (T0, None)})
    assert ledger.connected(("A", 1)) == 1, "every id may be owned: ask from the first"
    ledger.contact(("A", 1), T0 + 5_000_000)
    with caplog.at_level(logging.ERROR):
        assert early(ledger, 1) == (False, False)
        assert early(ledger, 2) == (False, False)
        assert owned(ledger, 3) == (True, False), "fired after T0, while the daemon was down"
        assert owned(ledger, 4) == (True, False)
        assert ledger.wanted(("A", 1)) is None
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert ledger.not_owned == 2 and ledger.lost == 0 and errors == []
    assert owned(ledger, 3) == (False, False) and ledger.duplicates == 1


def test_first_contact_is_reported_once_per_boot_and_not_for_a_seeded_one() -> None:
    ledger = EventLedger({("A", 1): (T0, None), ("A", 2): 6, ("A", 4): (None, None)})
    assert ledger.contact(("A", 1), T0 + 1) is False
    assert ledger.contact(("A", 2), T0 + 1) is False
    assert ledger.connected(("A", 4)) is None, "a record with neither T0 nor an id is no record"
    assert ledger.contact(("A", 4), T0) is True
    assert ledger.contact(("A", 4), T0 + 99) is False
    assert ledger.connected(("A", 2)) == 7


def test_another_arm_with_the_same_boot_id_is_another_boot() -> None:
    """F1: arm B, plugged in where arm A was, happens to have A's boot_id. Its events below
    A's high-water mark are its own, not duplicates; A's missing events wait for A."""
    ledger = EventLedger({("A", 7): (T0, 10)})
    assert ledger.connected(("A", 7)) == 11
    assert ledger.accept(("A", 7), 12, T0 + 120) == (True, True)  # 11 is missing
    assert ledger.connected(("B", 7)) is None, "a boot met for the first time"
    assert ledger.lost == 0, "arm A has not rebooted: its event 11 may still come"
    ledger.contact(("B", 7), T0)
    assert [ledger.accept(("B", 7), i, T0 + 10 * i)[0] for i in (1, 2, 3)] == [True] * 3
    assert ledger.duplicates == 0
    assert ledger.connected(("A", 7)) == 11
