"""Sessions and captured points: create, list, close, idempotent triggers, bulk, validation."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from aacmm_daemon.store import (
    ConflictError,
    InvalidRecordError,
    MissingRecordError,
    PointRecord,
    Store,
    StoredPoint,
)

MakeRecord = Callable[..., PointRecord]


def test_create_and_read_sessions(store: Store) -> None:
    free = store.create_session("warm-up")
    cone = store.create_session("cone A", kind="cone", artefact={"id": "cone-A"})
    bar_artefact = {"id": "bar-1", "length_mm": 600.004}
    bar = store.create_session("bar", kind="length_bar", artefact=bar_artefact)
    assert (free.id, free.kind, free.artefact, free.closed, free.point_count) == (
        free.id,
        "free",
        None,
        False,
        0,
    )
    assert cone.artefact == {"id": "cone-A"}
    assert store.session(bar.id) == bar
    assert bar.artefact == {"id": "bar-1", "length_mm": 600.004}
    assert [s.id for s in store.sessions()] == [free.id, cone.id, bar.id]
    assert store.session(9999) is None
    assert bar.to_dict() == {
        "id": bar.id,
        "name": "bar",
        "kind": "length_bar",
        "artefact": {"id": "bar-1", "length_mm": 600.004},
        "created": bar.created,
        "closed_at": None,
        "point_count": 0,
        "closed": False,
    }


def test_open_session_is_the_newest_not_closed(store: Store) -> None:
    assert store.open_session() is None
    first = store.create_session("first")
    second = store.create_session("second")
    assert store.open_session() == second
    closed = store.close_session(second.id)
    assert closed is not None and closed.closed and closed.closed_at is not None
    assert store.open_session() == first
    again = store.close_session(second.id)
    assert again is not None and again.closed_at == closed.closed_at
    store.close_session(first.id)
    assert store.open_session() is None
    assert store.close_session(424242) is None


def test_session_inputs_are_checked(store: Store) -> None:
    with pytest.raises(InvalidRecordError, match="name must not be empty"):
        store.create_session("  ")
    with pytest.raises(InvalidRecordError, match="kind must be text"):
        store.create_session("x", kind=3)  # type: ignore[arg-type]
    with pytest.raises(InvalidRecordError, match="artefact must be a JSON object"):
        store.create_session("x", artefact=["cone-A"])  # type: ignore[arg-type]
    with pytest.raises(InvalidRecordError, match="artefact cannot be stored as JSON"):
        store.create_session("x", artefact={"diameter_mm": float("nan")})
    assert store.sessions() == []


def test_point_round_trip(store: Store, make_record: MakeRecord) -> None:
    session = store.create_session("s")
    record = make_record(reference_mm=[1.0, 2.0, 3.5], note="first", flags=3)
    point = store.add_point(session.id, record)
    assert isinstance(point, StoredPoint)
    assert point.session_id == session.id
    assert point.counts == (1, 2, 3, 4, 5, 16_777_215)
    assert point.q_deg == (10.0, -20.5, 30.25, 0.0, 179.999, -45.0)
    assert point.reference_mm == (1.0, 2.0, 3.5)
    assert store.point(session.id, point.id) == point
    assert store.points(session.id) == [point]
    assert store.session(session.id).point_count == 1  # type: ignore[union-attr]
    as_dict = point.to_dict()
    assert list(as_dict)[:2] == ["id", "session_id"]
    assert as_dict["counts"] == [1, 2, 3, 4, 5, 16_777_215]
    assert as_dict["reference_mm"] == [1.0, 2.0, 3.5]
    assert as_dict["x_mm"] == 812.5 and as_dict["device_time_us"] == 1_234_567


def test_a_stored_point_can_be_copied_to_another_session(
    store: Store, make_record: MakeRecord
) -> None:
    source, target = store.create_session("a"), store.create_session("b")
    original = store.add_point(source.id, make_record(reference_mm=[1, 2, 3]))
    copy = store.add_point(target.id, original)
    assert (copy.session_id, copy.reference_mm) == (target.id, (1.0, 2.0, 3.0))
    assert copy.q_deg == original.q_deg
    assert copy.id != original.id


def test_points_accept_mappings_and_numpy(store: Store, make_record: MakeRecord) -> None:
    session = store.create_session("s")
    data = make_record().to_dict()
    data["counts"] = np.arange(6, dtype=np.uint32)
    data["q_deg"] = np.linspace(-90.0, 90.0, 6)
    data["x_mm"] = np.float64(1.5)
    data["seq"] = np.uint8(200)
    point = store.add_point(session.id, data)
    assert point.counts == (0, 1, 2, 3, 4, 5)
    assert point.q_deg == tuple(np.linspace(-90.0, 90.0, 6).tolist())
    assert type(point.seq) is int and point.seq == 200
    assert store.point(session.id, point.id) == point


def test_a_redelivered_trigger_is_stored_once(store: Store, make_record: MakeRecord) -> None:
    session = store.create_session("s")
    trigger = make_record(source="trigger", event_id=5, boot_id=0xDEADBEEF)
    first = store.add_point(session.id, trigger)
    assert store.add_point(session.id, trigger) == first
    after_replug = store.add_point(session.id, make_record(source="trigger", event_id=5, boot_id=1))
    no_boot = store.add_point(session.id, make_record(source="trigger", event_id=5))
    assert store.add_point(session.id, make_record(source="trigger", event_id=5)) == no_boot
    assert len({first.id, after_replug.id, no_boot.id}) == 3
    manual = [store.add_point(session.id, make_record()) for _ in range(2)]
    assert manual[0].id != manual[1].id
    assert len(store.points(session.id)) == 5  # type: ignore[arg-type]
    assert store.stats()["points"] == 5


def test_a_trigger_goes_to_the_open_session_or_is_noted_delivered(
    store: Store, make_record: MakeRecord
) -> None:
    """One transaction finds the open session and stores the trigger's point in it."""
    store.record_boot(7, 1000, "ARM")

    def trigger(event_id: int) -> PointRecord:
        return make_record(source="trigger", event_id=event_id, boot_id=7, arm_serial="ARM")

    assert store.add_trigger(trigger(4)).result() is None, "no session is open"
    assert tuple(store.known_boots()[("ARM", 7)]) == (1000, 4), "but the trigger is delivered"
    store.create_session("closed")
    store.close_session(1)
    session = store.create_session("open")
    stored = store.add_trigger(trigger(5)).result()
    assert stored is not None and stored.session_id == session.id
    assert store.add_trigger(trigger(5)).result() == stored, "a redelivered trigger is stored once"
    assert store.points(session.id) == [stored] and store.stats()["points"] == 1


def test_closed_and_unknown_sessions(store: Store, make_record: MakeRecord) -> None:
    session = store.create_session("s")
    trigger = make_record(source="trigger", event_id=1, boot_id=9)
    stored = store.add_point(session.id, trigger)
    store.close_session(session.id)
    with pytest.raises(ConflictError, match=f"session {session.id} is closed"):
        store.add_point(session.id, make_record())
    assert store.add_point(session.id, trigger) == stored
    with pytest.raises(MissingRecordError, match="session 77 does not exist"):
        store.add_point(77, make_record())
    assert store.points(77) is None
    assert store.point(77, stored.id) is None
    assert store.point(session.id, stored.id + 1000) is None


def test_delete_and_annotate(store: Store, make_record: MakeRecord) -> None:
    session = store.create_session("s")
    other = store.create_session("other")
    keep, drop = (store.add_point(session.id, make_record(seq=i)) for i in range(2))
    annotated = store.annotate_point(session.id, keep.id, "touched the seat twice")
    assert annotated is not None and annotated.note == "touched the seat twice"
    assert store.annotate_point(session.id, keep.id, None).note is None  # type: ignore[union-attr]
    assert store.annotate_point(other.id, keep.id, "wrong session") is None
    assert store.delete_point(other.id, drop.id) is False
    assert store.delete_point(session.id, drop.id) is True
    assert store.delete_point(session.id, drop.id) is False
    assert [p.id for p in store.points(session.id)] == [keep.id]  # type: ignore[union-attr]
    assert store.stats()["points"] == 1
    replacement = store.add_point(session.id, make_record())
    assert replacement.id > drop.id, "ids are never reused after a delete"


def test_bulk_insert_is_one_transaction(store: Store, make_record: MakeRecord) -> None:
    session = store.create_session("s")
    stored = store.add_points_many(session.id, (make_record(seq=i) for i in range(50)))
    assert [p.seq for p in stored] == list(range(50))
    assert store.points(session.id) == stored
    bad = make_record()
    object.__setattr__(bad, "source", "bogus")
    with pytest.raises(ConflictError, match="database refused"):
        store.add_points_many(session.id, [make_record(seq=100), bad])
    assert len(store.points(session.id)) == 50  # type: ignore[arg-type]
    assert store.stats()["points"] == 50
    assert store.add_points_many(session.id, []) == []


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"source": "probe"}, "source must be one of trigger, manual"),
        ({"counts": [1, 2, 3]}, "counts must have 6 values"),
        ({"counts": [1, 2, 3, 4, 5, 6.5]}, r"counts\[5\] must be an integer"),
        ({"q_deg": [0.0] * 5 + [float("nan")]}, r"q_deg\[5\] must be finite"),
        ({"q_deg": "0,0,0,0,0,0"}, "q_deg must be a list of numbers"),
        ({"x_mm": "812.5"}, "x_mm must be a number"),
        ({"reference_mm": [1.0, 2.0]}, "reference_mm must have 3 values"),
        ({"event_id": True}, "event_id must be an integer"),
        ({"seq": 2**64}, "does not fit in a 64-bit integer"),
        ({"note": 5}, "note must be text"),
    ],
)
def test_bad_points_are_refused_with_the_field_name(
    make_record: MakeRecord, overrides: dict[str, object], message: str
) -> None:
    with pytest.raises(InvalidRecordError, match=message):
        make_record(**overrides)


def test_bad_mappings_are_refused(store: Store, make_record: MakeRecord) -> None:
    session = store.create_session("s")
    data = make_record().to_dict()
    with pytest.raises(InvalidRecordError, match=r"unknown point field.*colour"):
        store.add_point(session.id, {**data, "colour": "red"})
    del data["x_mm"], data["seq"]
    with pytest.raises(InvalidRecordError, match=r"missing point field.*seq, x_mm"):
        store.add_point(session.id, data)
    with pytest.raises(InvalidRecordError, match="session_id must be an integer"):
        store.add_point("1", make_record())  # type: ignore[arg-type]
    assert store.points(session.id) == []


def test_counters_survive_reopen(db_path: Path, make_record: MakeRecord) -> None:
    with Store(db_path) as store:
        session = store.create_session("s")
        store.add_points_many(session.id, [make_record(seq=i) for i in range(3)])
    with Store(db_path) as store:
        stats = store.stats()
        assert (stats["points"], stats["sessions"], stats["writes"]) == (3, 1, 0)
        store.add_point(session.id, make_record())
        stats = store.stats()
        assert (stats["points"], stats["writes"], stats["queue_depth"]) == (4, 1, 0)
        assert stats["last_commit_ms"] >= 0.0


def test_delivered_events_give_the_highest_stored_trigger_per_boot(
    store: Store, make_record: MakeRecord
) -> None:
    first = store.create_session("first")
    second = store.create_session("second")
    store.add_point(first.id, make_record(source="trigger", event_id=3, boot_id=7))
    store.add_point(second.id, make_record(source="trigger", event_id=9, boot_id=7))
    store.add_point(second.id, make_record(source="trigger", event_id=2, boot_id=8))
    store.add_point(second.id, make_record(source="manual"))
    assert store.delivered_events() == {("", 7): 9, ("", 8): 2}  # boots of an arm without serial


def test_calibration_points_are_the_stored_angles_and_references_as_arrays(
    store: Store, make_record: MakeRecord
) -> None:
    session = store.create_session("references", kind="reference")
    stored = store.add_points_many(
        session.id,
        [
            make_record(seq=1, q_deg=[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], reference_mm=[1.5, 2.5, 3.5]),
            make_record(seq=2, q_deg=[-1.0, 0.0, 0.125, 90.0, -90.0, 180.0]),
        ],
    )
    found = store.calibration_session(session.id)
    assert found is not None and found[0] == store.session(session.id)
    points = found[1]
    assert points.ids == tuple(p.id for p in stored) and len(points) == 2
    assert points.q_deg.tolist() == [list(p.q_deg) for p in stored]
    assert points.referenced.tolist() == [True, False]
    assert points.reference_mm[0].tolist() == [1.5, 2.5, 3.5]
    assert np.isnan(points.reference_mm[1]).all()
    empty = store.create_session("none")
    assert store.calibration_session(empty.id)[1].q_deg.shape == (0, 6)
    assert store.calibration_session(10**6) is None
