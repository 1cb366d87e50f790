"""Arm boots: first contact T0 is kept once per boot and merged with the highest stored trigger.

A boot is (serial, boot_id): two arms that drew the same boot_id are two boots."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from aacmm_daemon.store import InvalidRecordError, PointRecord, Store


def test_record_boot_keeps_the_first_t0(store: Store) -> None:
    assert store.record_boot(0xDEADBEEF, 1_000_000, "AACMM-7") == 1_000_000
    assert store.record_boot(0xDEADBEEF, 9_000_000, "AACMM-7") == 1_000_000
    assert store.known_boots() == {("AACMM-7", 0xDEADBEEF): (1_000_000, None)}


def test_known_boots_merge_t0_with_the_highest_stored_trigger(
    store: Store, make_record: Callable[..., PointRecord]
) -> None:
    session = store.create_session("s")
    store.record_boot(1, 50, "A")
    store.record_boot(2, 60, "A")
    trigger = {"source": "trigger", "arm_serial": "A"}
    store.add_point(session.id, make_record(**trigger, event_id=3, boot_id=1))
    store.add_point(session.id, make_record(**trigger, event_id=8, boot_id=1))
    store.add_point(session.id, make_record(**trigger, event_id=2, boot_id=9))
    assert store.known_boots() == {("A", 1): (50, 8), ("A", 2): (60, None), ("A", 9): (None, 2)}


def test_two_arms_with_the_same_boot_id_are_two_boots(
    store: Store, make_record: Callable[..., PointRecord]
) -> None:
    session = store.create_session("s")
    assert store.record_boot(7, 50, "ARM-A") == 50
    assert store.record_boot(7, 90, "ARM-B") == 90, "another arm's first contact"
    a = store.add_point(
        session.id, make_record(source="trigger", event_id=3, boot_id=7, arm_serial="ARM-A")
    )
    b = store.add_point(
        session.id, make_record(source="trigger", event_id=3, boot_id=7, arm_serial="ARM-B")
    )
    assert a.id != b.id, "the same event id of another arm is not a duplicate"
    assert store.known_boots() == {("ARM-A", 7): (50, 3), ("ARM-B", 7): (90, 3)}


def test_the_record_survives_a_reopen(db_path: Path) -> None:
    with Store(db_path) as store:
        store.record_boot(5, 2**40, "")
    with Store(db_path) as store:
        assert store.known_boots() == {("", 5): (2**40, None)}


@pytest.mark.parametrize(
    ("boot_id", "t0", "serial"),
    [(-1, 0, "A"), (1, -5, "A"), (1.5, 0, "A"), (1, 2**64, "A"), (1, 0, None)],
)
def test_bad_boot_records_are_refused(
    store: Store, boot_id: object, t0: object, serial: object
) -> None:
    with pytest.raises(InvalidRecordError):
        store.record_boot(boot_id, t0, serial)  # type: ignore[arg-type]
    assert store.known_boots() == {}


def test_triggers_delivered_without_a_session_or_deleted_stay_delivered(
    store: Store, make_record: Callable[..., PointRecord]
) -> None:
    def trigger(event_id: int) -> PointRecord:
        return make_record(source="trigger", event_id=event_id, boot_id=1, arm_serial="A")

    store.record_boot(1, 50, "A")
    assert store.add_trigger(trigger(4)).result() is None, "no session is open"
    assert store.known_boots() == {("A", 1): (50, 4)}
    session = store.create_session("s")
    record = make_record(source="trigger", event_id=6, boot_id=1, arm_serial="A")
    point = store.add_point(session.id, record)
    assert store.known_boots() == {("A", 1): (50, 6)}
    assert store.delete_point(session.id, point.id)
    assert store.known_boots() == {("A", 1): (50, 6)}, "a deleted mis-trigger must not be replayed"
    store.close_session(session.id)
    assert store.add_trigger(trigger(2)).result() is None
    assert store.known_boots() == {("A", 1): (50, 6)}, "the high-water mark never goes down"
