"""Schema migrations: from an empty file, idempotent on reopen, one transaction per step."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from aacmm_daemon.store import Store, StoreError
from aacmm_daemon.store.database import Database
from aacmm_daemon.store.migrations import MIGRATIONS, Migration, latest_version, migrate

EXPECTED_TABLES = {
    "sessions",
    "points",
    "parameter_sets",
    "activations",
    "calibrations",
    "calibration_sessions",
    "verifications",
    "probes",
    "active_probe",
    "arm_boot_records",
}


def _user_version(path: Path) -> int:
    with sqlite3.connect(path) as conn:
        return int(conn.execute("PRAGMA user_version").fetchone()[0])


def _tables(path: Path) -> set[str]:
    with sqlite3.connect(path) as conn:
        rows = conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'").fetchall()
    return {name for (name,) in rows} - {"sqlite_sequence"}


def test_empty_file_is_migrated_to_the_latest_version(db_path: Path) -> None:
    with Store(db_path) as store:
        assert store.schema_version == latest_version() == len(MIGRATIONS)
    assert _user_version(db_path) == latest_version()
    assert _tables(db_path) == EXPECTED_TABLES


def test_reopen_keeps_data_and_applies_nothing_twice(db_path: Path) -> None:
    with Store(db_path) as store:
        session = store.create_session("first")
    with Store(db_path) as store:
        assert store.schema_version == latest_version()
        assert store.session(session.id) == session
    assert _user_version(db_path) == latest_version()


def test_connection_settings(store: Store) -> None:
    pragmas = store._db.read(
        lambda conn: {
            name: conn.execute(f"PRAGMA {name}").fetchone()[0]
            for name in ("journal_mode", "synchronous", "foreign_keys", "busy_timeout")
        }
    )
    expected = {"journal_mode": "wal", "synchronous": 2, "foreign_keys": 1, "busy_timeout": 5000}
    assert pragmas == expected


def test_a_newer_schema_is_refused(db_path: Path) -> None:
    with Store(db_path):
        pass
    with sqlite3.connect(db_path) as conn:
        conn.execute(f"PRAGMA user_version = {latest_version() + 1}")
    with pytest.raises(StoreError, match="newer aacmm-daemon"):
        Store(db_path)


def test_a_failing_migration_rolls_back_and_keeps_the_previous_version(db_path: Path) -> None:
    first = Migration(1, "one table", ("CREATE TABLE a (x INTEGER)",))
    broken = Migration(2, "half done", ("CREATE TABLE b (x INTEGER)", "CREATE TABLE a (y)"))
    Database(db_path, [first]).close()
    with pytest.raises(StoreError, match=r"migration 2 \(half done\) failed.*version 1"):
        Database(db_path, [first, broken])
    assert _user_version(db_path) == 1
    assert _tables(db_path) == {"a"}
    fixed = Migration(2, "second table", ("CREATE TABLE b (x INTEGER)",))
    database = Database(db_path, [first, fixed])
    assert database.schema_version == 2
    database.close()
    assert _tables(db_path) == {"a", "b"}


def test_migration_numbers_must_follow_each_other(db_path: Path) -> None:
    gap = [Migration(1, "one", ("CREATE TABLE a (x)",)), Migration(3, "three", ("SELECT 1",))]
    with pytest.raises(StoreError, match="out of order"):
        Database(db_path, gap)


def test_an_unopenable_path_gives_a_store_error(tmp_path: Path) -> None:
    (tmp_path / "a_directory").mkdir()
    with pytest.raises(StoreError, match="cannot open the database"):
        Store(tmp_path / "a_directory")


def test_a_version_1_file_is_brought_forward_with_its_data_intact(db_path: Path) -> None:
    db_path.parent.mkdir(parents=True)
    with sqlite3.connect(db_path, isolation_level=None) as conn:
        assert migrate(conn, MIGRATIONS[:1]) == 1
        conn.execute("INSERT INTO sessions (name, kind, created) VALUES ('old', 'free', 1.0)")
        conn.execute(
            """INSERT INTO points (session_id, source, event_id, boot_id, seq, counts, q_deg,
                   device_time_us, host_time, x_mm, y_mm, z_mm, parameter_set_id, created)
               VALUES (1, 'trigger', 4, 77, 0, '[0,0,0,0,0,0]', '[0,0,0,0,0,0]', 5, 2.0,
                   1.0, 2.0, 3.0, 1, 2.0)"""
        )
    assert _user_version(db_path) == 1
    with Store(db_path) as store:
        assert store.schema_version == latest_version()
        assert [s.name for s in store.sessions()] == ["old"]
        [point] = store.points(1)
        assert point.temperatures_c is None, "points from before version 3 have none"
        assert (point.event_id, point.boot_id, point.x_mm) == (4, 77, 1.0)
        assert point.ijk is None, "a point stored before ijk existed has none"
        # A boot never recorded: its serial is unknown (empty), the highest delivered kept.
        assert store.known_boots() == {("", 77): (None, 4)}
        store.record_boot(77, 123, "AACMM-1")
        assert store.known_boots() == {("", 77): (None, 4), ("AACMM-1", 77): (123, None)}
    assert _tables(db_path) >= EXPECTED_TABLES


def test_a_version_2_file_keeps_its_boots_named_by_their_serial(db_path: Path) -> None:
    """Schema 3 names a boot by (serial, boot_id): the T0s and triggers of schema 2 carry over."""
    db_path.parent.mkdir(parents=True)
    with sqlite3.connect(db_path, isolation_level=None) as conn:
        assert migrate(conn, MIGRATIONS[:2]) == 2
        conn.execute("INSERT INTO sessions (name, kind, created) VALUES ('old', 'free', 1.0)")
        conn.execute(
            """INSERT INTO arm_boots (boot_id, t0_ticks, serial, first_seen, last_event_id)
               VALUES (77, 500, 'AACMM-1', 1.0, 2)"""
        )
        conn.execute(
            """INSERT INTO points (session_id, source, event_id, boot_id, seq, counts, q_deg,
                   device_time_us, host_time, x_mm, y_mm, z_mm, parameter_set_id, created)
               VALUES (1, 'trigger', 4, 77, 0, '[0,0,0,0,0,0]', '[0,0,0,0,0,0]', 5, 2.0,
                   1.0, 2.0, 3.0, 1, 2.0)"""
        )
    with Store(db_path) as store:
        assert store.known_boots() == {("AACMM-1", 77): (500, 4)}
        [point] = store.points(1)
        assert point.arm_serial == "AACMM-1"


def _version_5_point(conn: sqlite3.Connection, q_deg: str, reference_mm: str | None) -> None:
    conn.execute(
        """INSERT INTO points (session_id, source, seq, counts, q_deg, device_time_us,
               host_time, x_mm, y_mm, z_mm, parameter_set_id, reference_mm, created)
           VALUES (1, 'manual', 0, '[0,0,0,0,0,0]', ?, 5, 2.0, 1.0, 2.0, 3.0, 1, ?, 2.0)""",
        (q_deg, reference_mm),
    )


def test_a_version_5_file_gets_its_points_in_binary_with_the_same_numbers(db_path: Path) -> None:
    """Schema 6 adds float64 copies of the joint angles and references, backfilled from the
    JSON: a calibration reads the numbers it read before, bit for bit."""
    q_rows = [
        [0.1, -0.0, 1e-300, 179.999, -180.0, 5e-324],
        [0, 1, 2, 3, 4, 5],
        [10.0, -20.5, 30.25, 0.0, 179.999, -45.0],
    ]
    references = [[812.5, -12.25, 0.30000000000000004], None, [1e-13, 0.0, -1.5]]
    db_path.parent.mkdir(parents=True)
    with sqlite3.connect(db_path, isolation_level=None) as conn:
        assert migrate(conn, MIGRATIONS[:5]) == 5
        conn.execute("INSERT INTO sessions (name, kind, created) VALUES ('old', 'reference', 1.0)")
        for q, reference in zip(q_rows, references, strict=True):
            _version_5_point(
                conn, json.dumps(q), None if reference is None else json.dumps(reference)
            )
    with Store(db_path) as store:
        assert store.schema_version == latest_version()
        _, points = store.calibration_session(1)
        assert points.q_deg.tolist() == q_rows
        assert [list(p.q_deg) for p in store.points(1)] == q_rows
        assert points.referenced.tolist() == [True, False, True]
        assert points.reference_mm[[0, 2]].tolist() == [references[0], references[2]]
        assert np.isnan(points.reference_mm[1]).all()
        assert np.signbit(points.q_deg[0, 1]), "-0.0 stays negative zero"


def test_a_damaged_old_point_fails_the_calibration_read_as_before(db_path: Path) -> None:
    db_path.parent.mkdir(parents=True)
    with sqlite3.connect(db_path, isolation_level=None) as conn:
        assert migrate(conn, MIGRATIONS[:5]) == 5
        conn.execute("INSERT INTO sessions (name, kind, created) VALUES ('old', 'reference', 1.0)")
        _version_5_point(conn, "[1, 2, 3, 4, 5, 6]", "[1, 2, 3]")
        _version_5_point(conn, "[1, 2, 3]", None)
        _version_5_point(conn, "[1, 2, 3, 4, 5, 1" + "0" * 400 + "]", None)
        _version_5_point(conn, "[1, 2, 3, 4, 5, 6]", "[1, 2, true]")
    with Store(db_path) as store:
        assert len(store.points(1)) == 4, "the points themselves still read back"
        with pytest.raises(StoreError, match="damaged"):
            store.calibration_session(1)
