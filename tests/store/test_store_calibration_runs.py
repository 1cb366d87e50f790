"""A calibration's identified set and its report, stored together in one transaction."""

from __future__ import annotations

import contextlib
import json
import math
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from aacmm_daemon.store import InvalidRecordError, MissingRecordError, Store
from aacmm_daemon.store.records import CalibrationPoints
from aacmm_daemon.store.sessions import _CALIBRATION_QUERY, _sorted

NOMINAL = {
    "model": "dh",
    "joints": [{"a_mm": 0, "d_mm": 376, "theta_deg": 0, "alpha_deg": -90}] * 6,
    "probe_mm": [0, 0, 98],
}


def _report(parameter_set_id: int) -> dict[str, Any]:
    return {
        "rank": 23,
        "points": [{"index": i, "residual_mm": [0.1 * i, -0.5, 1e-13]} for i in range(3)],
        "traceability": {"parameter_sets": {"nominal": 1, "identified": parameter_set_id}},
        "unit": "°C",
    }


def test_the_set_and_its_report_are_one_commit_linked_both_ways(
    store: Store, db_path: Path
) -> None:
    fit = store.create_session("fit", kind="reference").id
    validation = store.create_session("validation", kind="reference").id
    commits = store.stats()["commits"]
    produced, calibration = store.add_calibration_with_set(
        NOMINAL, "identified from session 1", _report, [fit], [validation]
    )
    assert store.stats()["commits"] == commits + 1
    assert produced == store.parameter_set(produced.id)
    assert (produced.source, produced.calibration_id) == ("calibration", calibration.id)
    assert calibration == store.calibration(calibration.id)
    assert calibration.report == _report(produced.id)
    assert calibration.parameter_set_id == produced.id
    assert (calibration.session_ids, calibration.validation_session_ids) == ((fit,), (validation,))
    with contextlib.closing(sqlite3.connect(db_path)) as conn:
        stored = conn.execute("SELECT typeof(report), report FROM calibrations").fetchone()
    assert stored[0] == "text" and json.loads(stored[1]) == calibration.report


def test_a_report_with_arrays_is_returned_as_it_reads_back(store: Store) -> None:
    session = store.create_session("fit", kind="reference").id
    _, calibration = store.add_calibration_with_set(
        NOMINAL, "", lambda _: {"singular_values": np.array([3.0, 1e-9])}, [session], []
    )
    assert calibration.report == {"singular_values": [3.0, 1e-9]}
    assert calibration == store.calibration(calibration.id)
    named = {"name": "NaN or Infinity, in words", "change": [-1.5, 0.0]}
    _, calibration = store.add_calibration_with_set(NOMINAL, "", lambda _: named, [session], [])
    assert calibration.report == named
    assert calibration == store.calibration(calibration.id)


def test_nothing_is_stored_when_the_report_or_a_session_is_refused(store: Store) -> None:
    session = store.create_session("fit", kind="reference").id
    with pytest.raises(InvalidRecordError, match="report cannot be stored as JSON"):
        store.add_calibration_with_set(NOMINAL, "", lambda _: {"rank": float("nan")}, [session], [])
    with pytest.raises(InvalidRecordError, match="report cannot be stored as JSON"):
        store.add_calibration_with_set(NOMINAL, "", lambda _: {"x": [-math.inf]}, [session], [])
    with pytest.raises(MissingRecordError, match="session 40 does not exist"):
        store.add_calibration_with_set(NOMINAL, "", _report, [session], [40])

    def failing(parameter_set_id: int) -> dict[str, Any]:
        raise ValueError(f"no report for set {parameter_set_id}")

    with pytest.raises(ValueError, match="no report for set"):
        store.add_calibration_with_set(NOMINAL, "", failing, [session], [])
    with pytest.raises(InvalidRecordError, match="parameters must be a JSON object"):
        store.add_calibration_with_set([1], "", _report, [session], [])  # type: ignore[arg-type]
    assert store.parameter_sets() == [] and store.calibrations() == []


def test_calibration_points_keep_the_temperatures_read_with_each_point(
    store: Store, make_record: Any
) -> None:
    session = store.create_session("warm", kind="reference")
    store.add_points_many(
        session.id,
        [
            make_record(seq=1, temperatures_c=[20.5, None, 21.0]),
            make_record(seq=2),
            make_record(seq=3, temperatures_c=[]),
        ],
    )
    found = store.calibration_session(session.id)
    assert found is not None
    assert found[1].temperatures_c == ((20.5, None, 21.0), None, ())
    assert not found[1].referenced.any()


def test_a_calibration_session_is_the_session_as_read_alone(store: Store, make_record: Any) -> None:
    """Session and points come from one statement; the session is the one `session` gives."""
    artefact = {"id": "cone-A", "uncertainty_mm": 0.002}
    full = store.create_session("full", kind="cone", artefact=artefact)
    store.add_points_many(full.id, [make_record(seq=k) for k in range(3)])
    store.close_session(full.id)
    empty = store.create_session("empty")
    for session in (full, empty):
        found = store.calibration_session(session.id)
        assert found is not None and found[0] == store.session(session.id)
        assert len(found[1]) == found[0].point_count
    assert found[0].point_count == 0 and found[1].q_deg.shape == (0, 6)
    assert store.calibration_session(empty.id + 1) is None


def test_a_calibration_reads_the_index_by_session_alone(store: Store, db_path: Path) -> None:
    """Every column the calibration read needs is in the index (schema 8): no row is visited."""
    store.create_session("fit", kind="reference")
    with contextlib.closing(sqlite3.connect(db_path)) as conn:
        plan = conn.execute(f"EXPLAIN QUERY PLAN {_CALIBRATION_QUERY}", (1,)).fetchall()
    assert any("COVERING INDEX points_by_session" in step[-1] for step in plan), plan


def test_points_aggregated_out_of_order_are_put_back_in_id_order() -> None:
    points = CalibrationPoints(
        ids=(7, 3, 5),
        q_deg=np.arange(18.0).reshape(3, 6),
        reference_mm=np.array([[1.0, 2.0, 3.0], [np.nan] * 3, [4.0, 5.0, 6.0]]),
        referenced=np.array([True, False, True]),
        temperatures_c=(None, (20.0,), None),
    )
    ordered = _sorted(points)
    assert ordered.ids == (3, 5, 7)
    assert ordered.q_deg[:, 0].tolist() == [6.0, 12.0, 0.0]
    assert ordered.referenced.tolist() == [False, True, True]
    assert ordered.reference_mm[1].tolist() == [4.0, 5.0, 6.0]
    assert ordered.temperatures_c == ((20.0,), None, None)
