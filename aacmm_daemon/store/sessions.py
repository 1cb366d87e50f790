"""Measurement sessions and their captured points (runs on the owner thread).

A probe trigger may be delivered twice (the link re-requests events after a reconnect), so a
point carrying an event id is stored at most once per (session, boot id, event id): a repeat
returns the point already stored, even when the session has been closed since.
"""

from __future__ import annotations

import dataclasses
import sqlite3
from collections.abc import Callable, Sequence

import numpy as np

from aacmm_daemon.store.boots import note_delivered
from aacmm_daemon.store.errors import ConflictError, MissingRecordError, StoreError
from aacmm_daemon.store.records import CalibrationPoints, PointRecord, Session, StoredPoint
from aacmm_daemon.store.values import calibration_f64, dump_json, load_json

Clock = Callable[[], float]

_SESSION_COLUMNS = """id, name, kind, artefact, created, closed_at,
    (SELECT count(*) FROM points WHERE points.session_id = sessions.id) AS point_count"""

_RECORD_FIELDS = tuple(f.name for f in dataclasses.fields(PointRecord))

_POINT_COLUMNS = """id, session_id, source, event_id, boot_id, seq, counts, q_deg,
    device_time_us, host_time, x_mm, y_mm, z_mm, parameter_set_id, flags, reference_mm,
    note, created, ijk, temperatures_c, arm_serial"""


def _session(row: sqlite3.Row | None) -> Session | None:
    if row is None:
        return None
    return Session(
        id=row["id"],
        name=row["name"],
        kind=row["kind"],
        artefact=load_json(row["artefact"]),
        created=row["created"],
        closed_at=row["closed_at"],
        point_count=row["point_count"],
    )


def _point(row: sqlite3.Row) -> StoredPoint:
    reference = load_json(row["reference_mm"])
    ijk = load_json(row["ijk"])
    temperatures = load_json(row["temperatures_c"])
    return StoredPoint(
        id=row["id"],
        session_id=row["session_id"],
        source=row["source"],
        event_id=row["event_id"],
        boot_id=row["boot_id"],
        arm_serial=row["arm_serial"],
        seq=row["seq"],
        counts=tuple(load_json(row["counts"])),
        q_deg=tuple(load_json(row["q_deg"])),
        device_time_us=row["device_time_us"],
        host_time=row["host_time"],
        x_mm=row["x_mm"],
        y_mm=row["y_mm"],
        z_mm=row["z_mm"],
        parameter_set_id=row["parameter_set_id"],
        flags=row["flags"],
        reference_mm=None if reference is None else tuple(reference),
        note=row["note"],
        created=row["created"],
        ijk=None if ijk is None else tuple(ijk),
        temperatures_c=None if temperatures is None else tuple(temperatures),
    )


def create_session(
    conn: sqlite3.Connection, clock: Clock, name: str, kind: str, artefact: str | None
) -> Session:
    cursor = conn.execute(
        "INSERT INTO sessions (name, kind, artefact, created) VALUES (?, ?, ?, ?)",
        (name, kind, artefact, clock()),
    )
    return get_session(conn, int(cursor.lastrowid or 0))  # type: ignore[return-value]


def get_session(conn: sqlite3.Connection, session_id: int) -> Session | None:
    row = conn.execute(f"SELECT {_SESSION_COLUMNS} FROM sessions WHERE id = ?", (session_id,))
    return _session(row.fetchone())


def list_sessions(conn: sqlite3.Connection, after: int = 0, limit: int = -1) -> list[Session]:
    """Sessions with an id above `after`, oldest first, at most `limit` (-1: all)."""
    rows = conn.execute(
        f"SELECT {_SESSION_COLUMNS} FROM sessions WHERE id > ? ORDER BY id LIMIT ?", (after, limit)
    )
    return [_session(row) for row in rows]  # type: ignore[misc]


_NEWEST_OPEN = "FROM sessions WHERE closed_at IS NULL ORDER BY id DESC LIMIT 1"


def open_session(conn: sqlite3.Connection) -> Session | None:
    return _session(conn.execute(f"SELECT {_SESSION_COLUMNS} {_NEWEST_OPEN}").fetchone())


def close_session(conn: sqlite3.Connection, clock: Clock, session_id: int) -> Session | None:
    """Closing twice keeps the first closing time."""
    conn.execute(
        "UPDATE sessions SET closed_at = ? WHERE id = ? AND closed_at IS NULL",
        (clock(), session_id),
    )
    return get_session(conn, session_id)


def count_sessions(conn: sqlite3.Connection) -> int:
    return int(conn.execute("SELECT count(*) FROM sessions").fetchone()[0])


def count_points(conn: sqlite3.Connection) -> int:
    return int(conn.execute("SELECT count(*) FROM points").fetchone()[0])


def _existing(conn: sqlite3.Connection, session_id: int, record: PointRecord) -> StoredPoint | None:
    if record.event_id is None:
        return None
    row = conn.execute(
        f"""SELECT {_POINT_COLUMNS} FROM points
            WHERE session_id = ? AND coalesce(arm_serial, '') = coalesce(?, '')
              AND coalesce(boot_id, -1) = coalesce(?, -1) AND event_id = ?""",
        (session_id, record.arm_serial, record.boot_id, record.event_id),
    ).fetchone()
    return None if row is None else _point(row)


def _insert(
    conn: sqlite3.Connection, session_id: int, record: PointRecord, created: float
) -> StoredPoint:
    reference = (
        None if record.reference_mm is None else dump_json("reference_mm", record.reference_mm)
    )
    cursor = conn.execute(
        """INSERT INTO points (session_id, source, event_id, boot_id, seq, counts, q_deg,
               device_time_us, host_time, x_mm, y_mm, z_mm, parameter_set_id, flags,
               reference_mm, note, created, ijk, temperatures_c, arm_serial, calibration_f64)
           VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)""",
        (
            session_id,
            record.source,
            record.event_id,
            record.boot_id,
            record.seq,
            dump_json("counts", record.counts),
            dump_json("q_deg", record.q_deg),
            record.device_time_us,
            record.host_time,
            record.x_mm,
            record.y_mm,
            record.z_mm,
            record.parameter_set_id,
            record.flags,
            reference,
            record.note,
            created,
            None if record.ijk is None else dump_json("ijk", record.ijk),
            None
            if record.temperatures_c is None
            else dump_json("temperatures_c", record.temperatures_c),
            record.arm_serial,
            calibration_f64(record.q_deg, record.reference_mm),
        ),
    )
    fields = {name: getattr(record, name) for name in _RECORD_FIELDS}
    return StoredPoint(
        id=int(cursor.lastrowid or 0), session_id=session_id, created=created, **fields
    )


def add_points(
    conn: sqlite3.Connection, clock: Clock, session_id: int, records: Sequence[PointRecord]
) -> tuple[list[StoredPoint], int]:
    """Store the records in order; return every stored point and how many are new."""
    row = conn.execute("SELECT closed_at FROM sessions WHERE id = ?", (session_id,)).fetchone()
    if row is None:
        raise MissingRecordError(f"session {session_id} does not exist")
    closed = row["closed_at"] is not None
    created = clock()
    stored: list[StoredPoint] = []
    new = 0
    for record in records:
        existing = _existing(conn, session_id, record)
        if existing is not None:
            stored.append(existing)
            continue
        if closed:
            raise ConflictError(f"session {session_id} is closed: it takes no more points")
        stored.append(_insert(conn, session_id, record, created))
        new += 1
    return stored, new


def add_trigger(
    conn: sqlite3.Connection, clock: Clock, record: PointRecord
) -> tuple[StoredPoint | None, int]:
    """A probe trigger's point into the newest open session, found in the same transaction
    (no session can close in between); with none open, the trigger is noted as delivered.
    Returns the stored point (None: no session) and how many points are new."""
    row = conn.execute(f"SELECT id {_NEWEST_OPEN}").fetchone()
    if row is None:
        if record.boot_id is not None and record.event_id is not None:
            note_delivered(conn, record.boot_id, record.event_id, record.arm_serial or "")
        return None, 0
    # The fewest statements: a trigger's commit is on the way to its announcement.
    existing = _existing(conn, row["id"], record)
    if existing is not None:
        return existing, 0
    return _insert(conn, row["id"], record, clock()), 1


def list_points(
    conn: sqlite3.Connection, session_id: int, after: int = 0, limit: int = -1
) -> list[StoredPoint] | None:
    if conn.execute("SELECT 1 FROM sessions WHERE id = ?", (session_id,)).fetchone() is None:
        return None
    rows = conn.execute(
        f"SELECT {_POINT_COLUMNS} FROM points WHERE session_id = ? AND id > ? ORDER BY id LIMIT ?",
        (session_id, after, limit),
    )
    return [_point(row) for row in rows]


_CALIBRATION_QUERY = """SELECT sessions.id AS id, name, kind, artefact, sessions.created AS created,
        closed_at, count(points.id) AS point_count, group_concat(points.id),
        CAST(group_concat(calibration_f64, '') AS BLOB),
        group_concat(CASE WHEN temperatures_c IS NOT NULL THEN points.id END),
        group_concat(temperatures_c)
    FROM sessions LEFT JOIN points ON points.session_id = sessions.id WHERE sessions.id = ?"""
"""A session and its points as one row: their binary columns concatenated (group_concat copies
the bytes as they are), so one `frombuffer` instead of Python objects per point (a 2,000-point
session: 0.7 ms, not 14; JSON text parsed as one array took 3). Every column is aggregated in
the same pass, so in the same order (the index's: by id, which is checked); temperatures
(group_concat skips NULLs) come with the ids of the points that have them. The index by session
holds every column read here (migration 8), so the rows themselves are never visited: a
third of the pages, and no lookup per point; after another connection's commit, SQLite reads
every page again. The session's own columns come in the same statement (its point count is
the aggregate's)."""


def _numbers(packed: bytes | None, count: int) -> np.ndarray:
    """(count, 9) floats, joint angles then reference, from concatenated binary columns (a
    read-only view of the bytes: take contiguous copies of its parts)."""
    if packed is None or len(packed) != 8 * 9 * count:
        raise StoreError(
            "stored points do not all have their joint angles: the database is damaged"
        )
    return np.frombuffer(packed, dtype="<f8").reshape(count, 9)


def calibration_session(
    conn: sqlite3.Connection, session_id: int
) -> tuple[Session, CalibrationPoints] | None:
    """The session (as `get_session` gives it) and its points, or None if there is none."""
    found = conn.execute(_CALIBRATION_QUERY, (session_id,)).fetchone()
    if found["id"] is None:
        return None
    session = _session(found)
    return session, _calibration_points(session.point_count, *tuple(found)[7:])


def _calibration_points(
    count: int, ids: str | None, packed: bytes | None, warm_ids: str | None, warm: str | None
) -> CalibrationPoints:
    """Only what a calibration reads of a session's points, in capture order."""
    if count == 0:
        return CalibrationPoints((), np.empty((0, 6)), np.empty((0, 3)), np.empty(0, dtype=bool))
    point_ids: list[int] = load_json(f"[{ids}]")
    readings: dict[int, list[float | None]] = (
        {}
        if warm_ids is None
        else dict(zip(load_json(f"[{warm_ids}]"), load_json(f"[{warm}]"), strict=True))
    )
    numbers = _numbers(packed, count)
    reference_mm = np.ascontiguousarray(numbers[:, 6:], dtype=float)
    points = CalibrationPoints(
        ids=tuple(point_ids),
        q_deg=np.ascontiguousarray(numbers[:, :6], dtype=float),
        reference_mm=reference_mm,
        referenced=~np.isnan(reference_mm).any(axis=1),
        temperatures_c=(
            tuple(None if (t := readings.get(i)) is None else tuple(t) for i in point_ids)
            if readings
            else (None,) * count
        ),
    )
    return points if point_ids == sorted(point_ids) else _sorted(points)


def _sorted(points: CalibrationPoints) -> CalibrationPoints:
    """In id order, should SQLite ever aggregate the rows in another order than its index's."""
    order = sorted(range(len(points)), key=points.ids.__getitem__)
    return CalibrationPoints(
        ids=tuple(points.ids[i] for i in order),
        q_deg=points.q_deg[order],
        reference_mm=points.reference_mm[order],
        referenced=points.referenced[order],
        temperatures_c=tuple(points.temperatures_c[i] for i in order),
    )


def get_point(conn: sqlite3.Connection, session_id: int, point_id: int) -> StoredPoint | None:
    row = conn.execute(
        f"SELECT {_POINT_COLUMNS} FROM points WHERE session_id = ? AND id = ?",
        (session_id, point_id),
    ).fetchone()
    return None if row is None else _point(row)


def delete_point(conn: sqlite3.Connection, session_id: int, point_id: int) -> bool:
    row = conn.execute(
        "SELECT boot_id, event_id, arm_serial FROM points WHERE session_id = ? AND id = ?",
        (session_id, point_id),
    ).fetchone()
    if row is not None and row["boot_id"] is not None and row["event_id"] is not None:
        # A deleted mis-trigger stays delivered: the arm must not replay it after a restart.
        serial = row["arm_serial"] or ""
        note_delivered(conn, int(row["boot_id"]), int(row["event_id"]), serial)
    cursor = conn.execute(
        "DELETE FROM points WHERE session_id = ? AND id = ?", (session_id, point_id)
    )
    return cursor.rowcount > 0


def annotate_point(
    conn: sqlite3.Connection, session_id: int, point_id: int, note: str | None
) -> StoredPoint | None:
    conn.execute(
        "UPDATE points SET note = ? WHERE session_id = ? AND id = ?", (note, session_id, point_id)
    )
    return get_point(conn, session_id, point_id)
