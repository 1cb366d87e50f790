"""The probe library: named styli with their tip offset and ball size, one of them selected.

The selection lives in a one-row table pointing at a probe, so it can never name a probe
that is not in the library.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable

from aacmm_daemon.store.records import Probe
from aacmm_daemon.store.values import dump_json, load_json

Clock = Callable[[], float]

_ACTIVE_ID = "(SELECT probe_id FROM active_probe WHERE slot = 1)"
_COLUMNS = f"""id, name, offset_x_mm, offset_y_mm, offset_z_mm, ball_diameter_mm, created,
    updated, coalesce(id = {_ACTIVE_ID}, 0) AS active, axis"""


def _probe(row: sqlite3.Row | None) -> Probe | None:
    if row is None:
        return None
    return Probe(
        id=row["id"],
        name=row["name"],
        offset_mm=(row["offset_x_mm"], row["offset_y_mm"], row["offset_z_mm"]),
        ball_diameter_mm=row["ball_diameter_mm"],
        created=row["created"],
        updated=row["updated"],
        active=bool(row["active"]),
        **({} if row["axis"] is None else {"axis": tuple(load_json(row["axis"]))}),
    )


def add_probe(
    conn: sqlite3.Connection,
    clock: Clock,
    name: str,
    offset_mm: tuple[float, ...],
    ball_diameter_mm: float,
    axis: tuple[float, ...] | None = None,
) -> Probe:
    """Adding a name that exists updates that probe in place (it keeps its id and selection)."""
    now = clock()
    conn.execute(
        """INSERT INTO probes (name, offset_x_mm, offset_y_mm, offset_z_mm, ball_diameter_mm,
                               created, updated, axis)
           VALUES (?, ?, ?, ?, ?, ?, ?, ?)
           ON CONFLICT (name) DO UPDATE SET
               offset_x_mm = excluded.offset_x_mm,
               offset_y_mm = excluded.offset_y_mm,
               offset_z_mm = excluded.offset_z_mm,
               ball_diameter_mm = excluded.ball_diameter_mm,
               updated = excluded.updated,
               axis = excluded.axis""",
        (name, *offset_mm, ball_diameter_mm, now, now, axis and dump_json("axis", axis)),
    )
    return get_probe(conn, name)  # type: ignore[return-value]


def get_probe(conn: sqlite3.Connection, name: str) -> Probe | None:
    return _probe(conn.execute(f"SELECT {_COLUMNS} FROM probes WHERE name = ?", (name,)).fetchone())


def list_probes(conn: sqlite3.Connection, after: str = "", limit: int = -1) -> list[Probe]:
    rows = conn.execute(
        f"SELECT {_COLUMNS} FROM probes WHERE name > ? ORDER BY name LIMIT ?", (after, limit)
    )
    return [_probe(row) for row in rows]  # type: ignore[misc]


def set_active_probe(conn: sqlite3.Connection, name: str) -> Probe | None:
    row = conn.execute("SELECT id FROM probes WHERE name = ?", (name,)).fetchone()
    if row is None:
        return None
    conn.execute(
        """INSERT INTO active_probe (slot, probe_id) VALUES (1, ?)
           ON CONFLICT (slot) DO UPDATE SET probe_id = excluded.probe_id""",
        (row["id"],),
    )
    return get_probe(conn, name)


def active_probe(conn: sqlite3.Connection) -> Probe | None:
    rows = conn.execute(f"SELECT {_COLUMNS} FROM probes WHERE id = {_ACTIVE_ID}")
    return _probe(rows.fetchone())
