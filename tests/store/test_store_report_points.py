"""A report's per-point entries: labelled in report order, held as columns, read back equal."""

from __future__ import annotations

import contextlib
import json
import math
import sqlite3
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pydantic_core
import pytest

from aacmm_daemon.kinematics.point_residuals import PointResiduals
from aacmm_daemon.services.observations import Contribution, ObservationData
from aacmm_daemon.store import InvalidRecordError, Store, StoreError, report_points
from aacmm_daemon.store.migrations import MIGRATIONS, migrate

PARAMETERS = {"model": "dh"}
"""The store keeps any parameter document; these tests are about the report."""


def _entry(k: int) -> dict[str, Any]:
    return {
        "index": k,
        "session_id": 3,
        "point_id": 2**40 + k,
        "residual_mm": [0.1 * k, -0.0, 5e-324],
        "weight": 1.0 if k % 3 else 0.25,
        "outlier": k % 4 == 1,
        "standardised": 1e300 / (k + 1),
    }


def _report(entries: list[Any]) -> Any:
    return lambda parameter_set_id: {
        "rank": 23,
        "points": entries,
        "warnings": [],
        "traceability": {"parameter_sets": {"identified": parameter_set_id}},
    }


def _stored(db_path: Path) -> tuple[str, bytes | None]:
    with contextlib.closing(sqlite3.connect(db_path)) as conn:
        return conn.execute("SELECT report, points FROM calibrations ORDER BY id DESC").fetchone()


def test_entries_round_trip_exactly() -> None:
    entries = [_entry(k) for k in range(50)]
    packed = report_points.encode(entries)
    assert packed is not None and len(packed) == 1 + 65 * 50
    decoded = report_points.decode(packed)
    assert decoded == entries
    assert pydantic_core.to_json(decoded) == pydantic_core.to_json(entries), "order and types"
    assert math.copysign(1.0, decoded[0]["residual_mm"][1]) == -1.0


@pytest.mark.parametrize(
    "change",
    [
        lambda e: e.update(session_id=None),
        lambda e: e.update(weight=1),
        lambda e: e.update(index=True),
        lambda e: e.update(outlier=0),
        lambda e: e.update(residual_mm=[0.0, 1.0]),
        lambda e: e.update(residual_mm=(0.0, 1.0, 2.0)),
        lambda e: e.update(point_id=2**63),
        lambda e: e.update(extra="x"),
        lambda e: e.pop("weight"),
        lambda e: e.update(standardised=math.inf),
    ],
)
def test_entries_of_another_shape_are_left_to_the_json(change: Any) -> None:
    entries = [_entry(k) for k in range(4)]
    change(entries[2])
    assert report_points.encode(entries) is None


def test_reordered_keys_are_left_to_the_json() -> None:
    entries = [_entry(0), dict(reversed(list(_entry(1).items())))]
    assert report_points.encode(entries) is None
    assert report_points.encode([]) is None and report_points.encode(None) is None


def test_a_report_is_stored_with_its_points_as_columns_and_reads_back_equal(
    store: Store, db_path: Path
) -> None:
    session = store.create_session("fit", kind="reference").id
    entries = [_entry(k) for k in range(20)]
    _, calibration = store.add_calibration_with_set(PARAMETERS, "", _report(entries), [session], [])
    text, packed = _stored(db_path)
    assert packed is not None and json.loads(text)["points"] == []
    assert list(json.loads(text)) == ["rank", "points", "warnings", "traceability"]
    read = store.calibration(calibration.id)
    assert read == calibration and read.report["points"] == entries
    assert pydantic_core.to_json(read.report) == pydantic_core.to_json(calibration.report)
    assert store.calibrations() == [read]


def test_points_of_another_shape_stay_in_the_json(store: Store, db_path: Path) -> None:
    session = store.create_session("fit", kind="reference").id
    entries = [{**_entry(0), "session_id": None, "point_id": None}]
    _, calibration = store.add_calibration_with_set(PARAMETERS, "", _report(entries), [session], [])
    text, packed = _stored(db_path)
    assert packed is None and json.loads(text)["points"] == entries
    assert store.calibration(calibration.id) == calibration


def test_a_non_finite_figure_in_the_points_is_refused_as_before(store: Store) -> None:
    session = store.create_session("fit", kind="reference").id
    for bad in (math.nan, -math.inf):
        entries = [_entry(0), {**_entry(1), "weight": bad}]
        with pytest.raises(InvalidRecordError, match="report cannot be stored as JSON"):
            store.add_calibration_with_set(PARAMETERS, "", _report(entries), [session], [])
    assert store.calibrations() == [] and store.parameter_sets() == []


def test_a_report_stored_before_schema_7_reads_as_it_was(db_path: Path) -> None:
    db_path.parent.mkdir(parents=True)
    entries = [_entry(k) for k in range(3)]
    report = {"rank": 23, "points": entries}
    with contextlib.closing(sqlite3.connect(db_path, isolation_level=None)) as conn:
        assert migrate(conn, MIGRATIONS[:6]) == 6
        conn.execute(
            "INSERT INTO calibrations (report, created) VALUES (?, 1.0)", (json.dumps(report),)
        )
    with Store(db_path) as store:
        assert store.calibration(1).report == report


def test_damaged_columns_are_a_store_error(store: Store, db_path: Path) -> None:
    session = store.create_session("fit", kind="reference").id
    entries = [_entry(k) for k in range(2)]
    _, calibration = store.add_calibration_with_set(PARAMETERS, "", _report(entries), [session], [])
    with contextlib.closing(sqlite3.connect(db_path, isolation_level=None)) as conn:
        conn.execute("UPDATE calibrations SET points = substr(points, 1, 40)")
    with pytest.raises(StoreError, match="damaged"):
        store.calibration(calibration.id)


def test_point_labels_follow_the_report_order_of_observations() -> None:
    """Reference points first, then seat touches, then sphere points, whatever the session
    order: the order the report's `points` list them in (services/observations.py)."""
    data = ObservationData(
        contributions=[
            Contribution(5, "sphere", "sphere", "s@s5", (50, 51, 52, 53)),
            Contribution(3, "cone", "fixed_point", "c@s3", (30, 31)),
            Contribution(4, "length_bar", "distance", "b@s4", ()),
            Contribution(1, "reference", "reference_points", None, (10, 11, 12)),
        ]
    )
    sessions, ids = data.point_ids()
    assert ids.tolist() == [10, 11, 12, 30, 31, 50, 51, 52, 53]
    assert sessions.tolist() == [1, 1, 1, 3, 3, 5, 5, 5, 5]
    assert [part.tolist() for part in ObservationData().point_ids()] == [[], []]


def _columns(entries: list[dict[str, Any]]) -> PointResiduals:
    """The entries as kinematics hands them over: columns."""
    return PointResiduals(
        [e["index"] for e in entries],
        np.array([e["residual_mm"] for e in entries]),
        np.array([e["weight"] for e in entries]),
        np.array([e["outlier"] for e in entries]),
        np.array([e["standardised"] for e in entries]),
        [e["session_id"] for e in entries],
        [e["point_id"] for e in entries],
    )


def test_entries_given_as_columns_are_stored_to_the_same_bytes() -> None:
    entries = [_entry(k) for k in range(30)]
    packed = report_points.encode(_columns(entries))
    assert packed == report_points.encode(entries)
    assert report_points.decode(packed) == entries


def test_columns_without_ids_or_finite_numbers_are_left_to_the_json() -> None:
    entries = [_entry(k) for k in range(3)]
    unlabelled = _columns(entries).columns()
    unlabelled["session_id"] = None
    bad = {**_columns(entries).columns(), "weight": np.array([1.0, math.nan, 1.0])}
    wrong_type = {**_columns(entries).columns(), "outlier": np.array([0, 1, 0])}
    short = {**_columns(entries).columns(), "standardised": np.ones(2)}
    for columns in (unlabelled, bad, wrong_type, short, {}):
        held = SimpleNamespace(columns=lambda columns=columns: columns)
        assert report_points.encode(held) is None
    assert report_points.encode(_columns([])) is None


def test_a_report_with_columns_is_stored_as_with_dicts(store: Store, db_path: Path) -> None:
    session = store.create_session("fit", kind="reference").id
    entries = [_entry(k) for k in range(20)]
    store.add_calibration_with_set(PARAMETERS, "", _report(entries), [session], [])
    as_dicts = _stored(db_path)
    _, calibration = store.add_calibration_with_set(
        PARAMETERS, "", _report(_columns(entries)), [session], []
    )
    assert _stored(db_path) == (
        as_dicts[0].replace('"identified":1', '"identified":2'),
        as_dicts[1],
    )
    read = store.calibration(calibration.id)
    assert read == calibration and read.report["points"] == entries


def test_columns_that_cannot_be_columns_go_to_the_json_as_dicts_would(
    store: Store, db_path: Path
) -> None:
    session = store.create_session("fit", kind="reference").id
    entries = [_entry(k) for k in range(3)]
    unlabelled = _columns(entries)
    unlabelled = PointResiduals(
        **{k: v for k, v in unlabelled.columns().items() if k not in ("session_id", "point_id")}
    )
    _, calibration = store.add_calibration_with_set(
        PARAMETERS, "", _report(unlabelled), [session], []
    )
    text, packed = _stored(db_path)
    assert packed is None and json.loads(text)["points"] == list(unlabelled)
    assert store.calibration(calibration.id) == calibration
    nan = {**_columns(entries).columns(), "residual_mm": np.full((3, 3), math.nan)}
    with pytest.raises(InvalidRecordError, match="report cannot be stored as JSON"):
        store.add_calibration_with_set(
            PARAMETERS, "", _report(PointResiduals(**nan)), [session], []
        )
