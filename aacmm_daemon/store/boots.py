"""Arm boots this host has met, and what it owns of each (runs on the owner thread).

SPEC section 11.2: a host owns a boot's probe events from first contact, the device clock
``T0`` of its first CLOCK reply from that boot, and keeps "the highest owned id delivered
(with T0 while there is none)" across restarts. A boot is named by the arm's serial and its
``boot_id`` (protocol 1.1): two arms may draw the same ``boot_id``. ``T0`` lives in
``arm_boot_records``; the highest delivered id is the larger of the highest trigger stored for
the boot and ``last_event_id``, which records triggers delivered while no session was open and
triggers whose point was deleted since, so neither is replayed into a session after a restart.
Points stored before boots had serials (schema 2) carry the serial their boot was recorded
with, or none (the empty serial) when their boot was never recorded.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable

Clock = Callable[[], float]

BootKey = tuple[str, int]
"""(serial, boot_id)."""

BootRecord = tuple[int | None, int | None]
"""(T0 in device ticks, highest delivered event id); either may be unknown (None)."""


def record_boot(
    conn: sqlite3.Connection, clock: Clock, boot_id: int, t0_ticks: int, serial: str
) -> int:
    """Keep the first T0 of a boot (meeting it again changes nothing); return the kept T0."""
    conn.execute(
        """INSERT INTO arm_boot_records (serial, boot_id, t0_ticks, first_seen)
           VALUES (?, ?, ?, ?) ON CONFLICT (serial, boot_id) DO NOTHING""",
        (serial, boot_id, t0_ticks, clock()),
    )
    row = conn.execute(
        "SELECT t0_ticks FROM arm_boot_records WHERE serial = ? AND boot_id = ?",
        (serial, boot_id),
    ).fetchone()
    return int(row[0])


def note_delivered(conn: sqlite3.Connection, boot_id: int, event_id: int, serial: str) -> None:
    """Raise the boot's delivered high-water mark (it never goes down)."""
    conn.execute(
        """UPDATE arm_boot_records SET last_event_id = max(coalesce(last_event_id, 0), ?)
           WHERE serial = ? AND boot_id = ?""",
        (event_id, serial, boot_id),
    )


def delivered_events(conn: sqlite3.Connection) -> dict[BootKey, int]:
    """The highest stored trigger id per boot."""
    rows = conn.execute(
        """SELECT coalesce(arm_serial, ''), boot_id, max(event_id) FROM points
           WHERE boot_id IS NOT NULL AND event_id IS NOT NULL
           GROUP BY coalesce(arm_serial, ''), boot_id"""
    )
    return {(str(serial), int(boot_id)): int(event_id) for serial, boot_id, event_id in rows}


def known_boots(conn: sqlite3.Connection) -> dict[BootKey, BootRecord]:
    """Every boot with a recorded T0 or a stored trigger (a v1 database has only the latter)."""
    known: dict[BootKey, BootRecord] = {
        (str(serial), int(boot_id)): (int(t0), None if last is None else int(last))
        for serial, boot_id, t0, last in conn.execute(
            "SELECT serial, boot_id, t0_ticks, last_event_id FROM arm_boot_records"
        )
    }
    for key, highest in delivered_events(conn).items():
        t0, last = known.get(key, (None, None))
        known[key] = (t0, highest if last is None else max(last, highest))
    return known
