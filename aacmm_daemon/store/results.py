"""Calibration reports and verification results (runs on the owner thread).

Both keep the sessions they were computed from, so a report can always be traced back to the
captured points behind it.
"""

from __future__ import annotations

import dataclasses
import sqlite3
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from aacmm_daemon.store import report_points
from aacmm_daemon.store.errors import MissingRecordError
from aacmm_daemon.store.parameter_sets import add_parameter_set, require_parameter_set
from aacmm_daemon.store.records import CalibrationRecord, ParameterRecord, VerificationRecord
from aacmm_daemon.store.values import dump_report, load_json, mapping

Clock = Callable[[], float]

_HELD: dict[str, Any] = {"points": []}
"""What the JSON holds in place of points stored as columns (keeping the key's position)."""

_CALIBRATION_COLUMNS = "id, report, points, created, parameter_set_id"


def _report(text: str | bytes, points: bytes | None) -> dict[str, Any]:
    """A stored report as it was given: its JSON, with its points put back if held apart."""
    report = load_json(text)
    if points is not None:
        report["points"] = report_points.decode(points)
    return report


def _require_sessions(conn: sqlite3.Connection, session_ids: Sequence[int]) -> None:
    for session_id in session_ids:
        if conn.execute("SELECT 1 FROM sessions WHERE id = ?", (session_id,)).fetchone() is None:
            raise MissingRecordError(f"session {session_id} does not exist")


def _insert_calibration(
    conn: sqlite3.Connection,
    created: float,
    report: str | bytes,
    session_ids: Sequence[int],
    validation_session_ids: Sequence[int],
    parameter_set_id: int | None,
    points: bytes | None = None,
) -> int:
    """The new calibration's id; the set it produced is linked back if it names no calibration.

    A report given as UTF-8 bytes is stored as TEXT all the same (the database is UTF-8).
    `points`, when given, are the report's `points` as columns (report_points.py).
    """
    cursor = conn.execute(
        """INSERT INTO calibrations (report, created, parameter_set_id, points)
           VALUES (CAST(? AS TEXT), ?, ?, ?)""",
        (report, created, parameter_set_id, points),
    )
    calibration_id = int(cursor.lastrowid or 0)
    conn.executemany(
        """INSERT INTO calibration_sessions (calibration_id, session_id, role, position)
           VALUES (?, ?, ?, ?)""",
        [
            (calibration_id, session_id, role, position)
            for role, ids in (("fit", session_ids), ("validation", validation_session_ids))
            for position, session_id in enumerate(ids)
        ],
    )
    if parameter_set_id is not None:
        conn.execute(
            "UPDATE parameter_sets SET calibration_id = ? WHERE id = ? AND calibration_id IS NULL",
            (calibration_id, parameter_set_id),
        )
    return calibration_id


def add_calibration(
    conn: sqlite3.Connection,
    clock: Clock,
    report: str,
    session_ids: Sequence[int],
    validation_session_ids: Sequence[int],
    parameter_set_id: int | None,
) -> CalibrationRecord:
    """The parameter set it produced is linked back if that set names no calibration yet."""
    _require_sessions(conn, [*session_ids, *validation_session_ids])
    require_parameter_set(conn, parameter_set_id)
    calibration_id = _insert_calibration(
        conn, clock(), report, session_ids, validation_session_ids, parameter_set_id
    )
    return get_calibration(conn, calibration_id)  # type: ignore[return-value]


def add_calibration_with_set(
    conn: sqlite3.Connection,
    clock: Clock,
    parameters: str,
    notes: str,
    report: Callable[[int], Mapping[str, Any]],
    session_ids: Sequence[int],
    validation_session_ids: Sequence[int],
) -> tuple[ParameterRecord, CalibrationRecord]:
    """A calibration's new set and its report (`report(set id)`), linked both ways.

    The calibration is returned as written, not read back: its report is the document given
    when that is what reads back (a 2,000-point report is 400 kB, 4 ms to parse again).
    """
    _require_sessions(conn, [*session_ids, *validation_session_ids])
    produced = add_parameter_set(conn, clock, parameters, "calibration", notes, None)
    document = mapping("report", report(produced.id))
    points = report_points.encode(document.get("points"))
    text, as_given = dump_report("report", document if points is None else {**document, **_HELD})
    created = clock()
    calibration_id = _insert_calibration(
        conn, created, text, session_ids, validation_session_ids, produced.id, points
    )
    calibration = CalibrationRecord(
        id=calibration_id,
        report=document if as_given else _report(text, points),
        created=created,
        parameter_set_id=produced.id,
        session_ids=tuple(session_ids),
        validation_session_ids=tuple(validation_session_ids),
    )
    return dataclasses.replace(produced, calibration_id=calibration_id), calibration


def _calibration(conn: sqlite3.Connection, row: sqlite3.Row) -> CalibrationRecord:
    links = conn.execute(
        """SELECT session_id, role FROM calibration_sessions
           WHERE calibration_id = ? ORDER BY role, position""",
        (row["id"],),
    ).fetchall()
    return CalibrationRecord(
        id=row["id"],
        report=_report(row["report"], row["points"]),
        created=row["created"],
        parameter_set_id=row["parameter_set_id"],
        session_ids=tuple(link["session_id"] for link in links if link["role"] == "fit"),
        validation_session_ids=tuple(
            link["session_id"] for link in links if link["role"] == "validation"
        ),
    )


def get_calibration(conn: sqlite3.Connection, calibration_id: int) -> CalibrationRecord | None:
    row = conn.execute(
        f"SELECT {_CALIBRATION_COLUMNS} FROM calibrations WHERE id = ?",
        (calibration_id,),
    ).fetchone()
    return None if row is None else _calibration(conn, row)


def list_calibrations(
    conn: sqlite3.Connection, after: int = 0, limit: int = -1
) -> list[CalibrationRecord]:
    rows = conn.execute(
        f"SELECT {_CALIBRATION_COLUMNS} FROM calibrations WHERE id > ? ORDER BY id LIMIT ?",
        (after, limit),
    )
    return [_calibration(conn, row) for row in rows.fetchall()]


def _verification(row: sqlite3.Row | None) -> VerificationRecord | None:
    if row is None:
        return None
    return VerificationRecord(
        id=row["id"],
        session_id=row["session_id"],
        parameter_set_id=row["parameter_set_id"],
        kind=row["kind"],
        result=load_json(row["result"]),
        created=row["created"],
    )


_VERIFICATION_COLUMNS = "id, session_id, parameter_set_id, kind, result, created"


def add_verification(
    conn: sqlite3.Connection,
    clock: Clock,
    session_id: int,
    parameter_set_id: int | None,
    kind: str,
    result: str,
) -> VerificationRecord:
    _require_sessions(conn, [session_id])
    require_parameter_set(conn, parameter_set_id)
    cursor = conn.execute(
        """INSERT INTO verifications (session_id, parameter_set_id, kind, result, created)
           VALUES (?, ?, ?, ?, ?)""",
        (session_id, parameter_set_id, kind, result, clock()),
    )
    return get_verification(conn, int(cursor.lastrowid or 0))  # type: ignore[return-value]


def get_verification(conn: sqlite3.Connection, verification_id: int) -> VerificationRecord | None:
    rows = conn.execute(
        f"SELECT {_VERIFICATION_COLUMNS} FROM verifications WHERE id = ?", (verification_id,)
    )
    return _verification(rows.fetchone())


_USED_SESSION = """CASE WHEN json_type(result, '$.session_ids') IS NULL THEN session_id = :session
    ELSE EXISTS (SELECT 1 FROM json_each(result, '$.session_ids') WHERE value = :session) END"""
"""A verification used a session if its result lists it in `session_ids` (a test plan measures
several), or, for one without that list, if it is the session it was stored with."""


def list_verifications(
    conn: sqlite3.Connection, session_id: int | None, after: int = 0, limit: int = -1
) -> list[VerificationRecord]:
    """The verifications above id `after` (at most `limit`), of every session or only those
    that used `session_id`, oldest first: the page is cut in SQL, not after loading them all."""
    used = "" if session_id is None else f"AND {_USED_SESSION}"
    rows = conn.execute(
        f"""SELECT {_VERIFICATION_COLUMNS} FROM verifications WHERE id > :after {used}
            ORDER BY id LIMIT :limit""",
        {"after": after, "limit": limit, "session": session_id},
    )
    return [_verification(row) for row in rows]  # type: ignore[misc]
