"""Versioned parameter sets and their activation history (runs on the owner thread).

Parameter sets are never edited: a new calibration adds a new set. Which one is active is
not a flag on the sets but the newest row of the activation log, so "exactly one active" holds
by construction and the history of what compensated the points, and since when, is kept.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable

from aacmm_daemon.store.errors import MissingRecordError
from aacmm_daemon.store.records import Activation, ParameterRecord
from aacmm_daemon.store.values import load_json

Clock = Callable[[], float]

_ACTIVE_ID = "(SELECT parameter_set_id FROM activations ORDER BY id DESC LIMIT 1)"
_COLUMNS = f"""id, parameters, source, notes, created, calibration_id,
    coalesce(id = {_ACTIVE_ID}, 0) AS active"""


def _record(row: sqlite3.Row | None) -> ParameterRecord | None:
    if row is None:
        return None
    return ParameterRecord(
        id=row["id"],
        parameters=load_json(row["parameters"]),
        source=row["source"],
        notes=row["notes"],
        created=row["created"],
        calibration_id=row["calibration_id"],
        active=bool(row["active"]),
    )


def require_parameter_set(conn: sqlite3.Connection, parameter_set_id: int | None) -> None:
    if parameter_set_id is None:
        return
    found = conn.execute("SELECT 1 FROM parameter_sets WHERE id = ?", (parameter_set_id,))
    if found.fetchone() is None:
        raise MissingRecordError(f"parameter set {parameter_set_id} does not exist")


def add_parameter_set(
    conn: sqlite3.Connection,
    clock: Clock,
    parameters: str,
    source: str,
    notes: str,
    calibration_id: int | None,
) -> ParameterRecord:
    """A set made by a calibration is linked both ways if the calibration has no set yet."""
    if calibration_id is not None:
        found = conn.execute("SELECT 1 FROM calibrations WHERE id = ?", (calibration_id,))
        if found.fetchone() is None:
            raise MissingRecordError(f"calibration {calibration_id} does not exist")
    cursor = conn.execute(
        """INSERT INTO parameter_sets (parameters, source, notes, created, calibration_id)
           VALUES (?, ?, ?, ?, ?)""",
        (parameters, source, notes, clock(), calibration_id),
    )
    parameter_set_id = int(cursor.lastrowid or 0)
    if calibration_id is not None:
        conn.execute(
            """UPDATE calibrations SET parameter_set_id = ?
               WHERE id = ? AND parameter_set_id IS NULL""",
            (parameter_set_id, calibration_id),
        )
    return get_parameter_set(conn, parameter_set_id)  # type: ignore[return-value]


def get_parameter_set(conn: sqlite3.Connection, parameter_set_id: int) -> ParameterRecord | None:
    rows = conn.execute(f"SELECT {_COLUMNS} FROM parameter_sets WHERE id = ?", (parameter_set_id,))
    return _record(rows.fetchone())


def list_parameter_sets(
    conn: sqlite3.Connection, after: int = 0, limit: int = -1
) -> list[ParameterRecord]:
    rows = conn.execute(
        f"SELECT {_COLUMNS} FROM parameter_sets WHERE id > ? ORDER BY id LIMIT ?", (after, limit)
    )
    return [_record(row) for row in rows]  # type: ignore[misc]


def active_parameter_set(conn: sqlite3.Connection) -> ParameterRecord | None:
    rows = conn.execute(f"SELECT {_COLUMNS} FROM parameter_sets WHERE id = {_ACTIVE_ID}")
    return _record(rows.fetchone())


def activate(
    conn: sqlite3.Connection, clock: Clock, parameter_set_id: int
) -> ParameterRecord | None:
    """Every activation is logged, re-activating the active set included (it is an audit trail)."""
    if get_parameter_set(conn, parameter_set_id) is None:
        return None
    conn.execute(
        "INSERT INTO activations (parameter_set_id, activated) VALUES (?, ?)",
        (parameter_set_id, clock()),
    )
    return get_parameter_set(conn, parameter_set_id)


def list_activations(conn: sqlite3.Connection) -> list[Activation]:
    rows = conn.execute("SELECT id, parameter_set_id, activated FROM activations ORDER BY id")
    return [Activation(row["id"], row["parameter_set_id"], row["activated"]) for row in rows]
