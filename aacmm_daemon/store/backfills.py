"""Data conversions of schema migrations that SQL alone cannot make.

Each runs inside its migration's transaction, after the migration's statements: the file is
either fully converted at the new version or left untouched at the previous one.
"""

from __future__ import annotations

import json
import math
import sqlite3

from aacmm_daemon.store.values import NO_REFERENCE, float64le

BATCH_ROWS = 5_000
"""Points converted per query: bounded memory on a database of millions of points."""


def _numbers(text: str | None, width: int) -> list[float] | None:
    """The JSON array `text` of `width` finite numbers; None if it is not one."""
    try:
        numbers = json.loads(text) if text is not None else None
        if not isinstance(numbers, list) or len(numbers) != width:
            return None
        if any(isinstance(v, bool) or not isinstance(v, int | float) for v in numbers):
            return None
        floats = [float(v) for v in numbers]
    except (ValueError, TypeError, OverflowError, RecursionError):
        return None
    return floats if all(map(math.isfinite, floats)) else None


def binary_points(conn: sqlite3.Connection) -> None:
    """`calibration_f64` of the points stored before schema 6, from their JSON columns.

    A point whose JSON is not what the store writes keeps a NULL: a calibration on its session
    then reports the database as damaged, as it did when it parsed the JSON itself.
    """
    after = 0
    while True:
        rows = conn.execute(
            "SELECT id, q_deg, reference_mm FROM points WHERE id > ? ORDER BY id LIMIT ?",
            (after, BATCH_ROWS),
        ).fetchall()
        if not rows:
            return
        converted = []
        for point_id, q_deg, reference_mm in rows:
            q = _numbers(q_deg, 6)
            reference = NO_REFERENCE if reference_mm is None else _numbers(reference_mm, 3)
            if q is not None and reference is not None:
                converted.append((float64le((*q, *reference)), point_id))
        conn.executemany("UPDATE points SET calibration_f64 = ? WHERE id = ?", converted)
        after = rows[-1][0]
