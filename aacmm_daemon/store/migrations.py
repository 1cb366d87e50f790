"""Numbered schema migrations; `PRAGMA user_version` records the last one applied.

Append new migrations at the end and never edit a released one: a database in the field is
brought forward by replaying exactly the steps it has not seen, each in its own transaction, so
a failure leaves the file at the previous version rather than half migrated.

Identifiers use AUTOINCREMENT so that an id, once handed to a client, is never reused after a
delete. `points.parameter_set_id` is a provenance label from the live pipeline and is
deliberately not a foreign key: a captured point must never be lost because of it.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from aacmm_daemon.store.backfills import binary_points
from aacmm_daemon.store.errors import StoreError


@dataclass(frozen=True)
class Migration:
    version: int
    description: str
    statements: tuple[str, ...]
    backfill: Callable[[sqlite3.Connection], None] | None = None
    """Run after the statements, in the same transaction: data SQL alone cannot convert."""


MIGRATIONS: tuple[Migration, ...] = (
    Migration(
        1,
        "initial schema: sessions, points, parameter sets, calibrations, verifications, probes",
        (
            """CREATE TABLE sessions (
                id INTEGER PRIMARY KEY AUTOINCREMENT,
                name TEXT NOT NULL CHECK (length(name) > 0),
                kind TEXT NOT NULL CHECK (length(kind) > 0),
                artefact TEXT,
                created REAL NOT NULL,
                closed_at REAL
            )""",
            """CREATE TABLE points (
                id INTEGER PRIMARY KEY AUTOINCREMENT,
                session_id INTEGER NOT NULL REFERENCES sessions (id),
                source TEXT NOT NULL CHECK (source IN ('trigger', 'manual')),
                event_id INTEGER,
                boot_id INTEGER,
                seq INTEGER NOT NULL,
                counts TEXT NOT NULL,
                q_deg TEXT NOT NULL,
                device_time_us INTEGER NOT NULL,
                host_time REAL NOT NULL,
                x_mm REAL NOT NULL,
                y_mm REAL NOT NULL,
                z_mm REAL NOT NULL,
                parameter_set_id INTEGER NOT NULL,
                flags INTEGER NOT NULL DEFAULT 0,
                reference_mm TEXT,
                note TEXT,
                created REAL NOT NULL
            )""",
            "CREATE INDEX points_by_session ON points (session_id, id)",
            """CREATE UNIQUE INDEX points_by_event
                ON points (session_id, coalesce(boot_id, -1), event_id)
                WHERE event_id IS NOT NULL""",
            """CREATE TABLE parameter_sets (
                id INTEGER PRIMARY KEY AUTOINCREMENT,
                parameters TEXT NOT NULL,
                source TEXT NOT NULL CHECK (length(source) > 0),
                notes TEXT NOT NULL DEFAULT '',
                created REAL NOT NULL,
                calibration_id INTEGER REFERENCES calibrations (id)
            )""",
            """CREATE TABLE activations (
                id INTEGER PRIMARY KEY AUTOINCREMENT,
                parameter_set_id INTEGER NOT NULL REFERENCES parameter_sets (id),
                activated REAL NOT NULL
            )""",
            """CREATE TABLE calibrations (
                id INTEGER PRIMARY KEY AUTOINCREMENT,
                report TEXT NOT NULL,
                created REAL NOT NULL,
                parameter_set_id INTEGER REFERENCES parameter_sets (id)
            )""",
            """CREATE TABLE calibration_sessions (
                calibration_id INTEGER NOT NULL REFERENCES calibrations (id),
                session_id INTEGER NOT NULL REFERENCES sessions (id),
                role TEXT NOT NULL CHECK (role IN ('fit', 'validation')),
                position INTEGER NOT NULL,
                PRIMARY KEY (calibration_id, role, position)
            )""",
            """CREATE TABLE verifications (
                id INTEGER PRIMARY KEY AUTOINCREMENT,
                session_id INTEGER NOT NULL REFERENCES sessions (id),
                parameter_set_id INTEGER REFERENCES parameter_sets (id),
                kind TEXT NOT NULL CHECK (length(kind) > 0),
                result TEXT NOT NULL,
                created REAL NOT NULL
            )""",
            "CREATE INDEX verifications_by_session ON verifications (session_id, id)",
            """CREATE TABLE probes (
                id INTEGER PRIMARY KEY AUTOINCREMENT,
                name TEXT NOT NULL UNIQUE CHECK (length(name) > 0),
                offset_x_mm REAL NOT NULL,
                offset_y_mm REAL NOT NULL,
                offset_z_mm REAL NOT NULL,
                ball_diameter_mm REAL NOT NULL CHECK (ball_diameter_mm >= 0),
                created REAL NOT NULL,
                updated REAL NOT NULL
            )""",
            """CREATE TABLE active_probe (
                slot INTEGER PRIMARY KEY CHECK (slot = 1),
                probe_id INTEGER NOT NULL REFERENCES probes (id)
            )""",
        ),
    ),
    Migration(
        2,
        "arm boots met: first contact T0 per boot, so ownership of its events survives restarts",
        (
            """CREATE TABLE arm_boots (
                boot_id INTEGER PRIMARY KEY,
                t0_ticks INTEGER NOT NULL CHECK (t0_ticks >= 0),
                serial TEXT NOT NULL,
                first_seen REAL NOT NULL,
                last_event_id INTEGER CHECK (last_event_id IS NULL OR last_event_id >= 0)
            )""",
        ),
    ),
    Migration(
        3,
        "probe direction: ijk of every captured point, the axis of every probe (JSON, nullable)",
        (
            "ALTER TABLE points ADD COLUMN ijk TEXT",
            "ALTER TABLE probes ADD COLUMN axis TEXT",
        ),
    ),
    Migration(
        4,
        "points: the arm's sensor temperatures when the point was taken",
        ("ALTER TABLE points ADD COLUMN temperatures_c TEXT",),
    ),
    Migration(
        5,
        "arm boots named by (serial, boot_id): two arms with the same boot_id are two boots",
        (
            "ALTER TABLE points ADD COLUMN arm_serial TEXT",
            """UPDATE points SET arm_serial =
                (SELECT serial FROM arm_boots WHERE arm_boots.boot_id = points.boot_id)
               WHERE boot_id IS NOT NULL""",
            """CREATE TABLE arm_boot_records (
                serial TEXT NOT NULL,
                boot_id INTEGER NOT NULL,
                t0_ticks INTEGER NOT NULL CHECK (t0_ticks >= 0),
                first_seen REAL NOT NULL,
                last_event_id INTEGER CHECK (last_event_id IS NULL OR last_event_id >= 0),
                PRIMARY KEY (serial, boot_id)
            )""",
            """INSERT INTO arm_boot_records (serial, boot_id, t0_ticks, first_seen, last_event_id)
               SELECT serial, boot_id, t0_ticks, first_seen, last_event_id FROM arm_boots""",
            "DROP TABLE arm_boots",
            "DROP INDEX points_by_event",
            """CREATE UNIQUE INDEX points_by_arm_event
                ON points (session_id, coalesce(arm_serial, ''), coalesce(boot_id, -1), event_id)
                WHERE event_id IS NOT NULL""",
        ),
    ),
    Migration(
        6,
        "points: joint angles and reference as one float64 BLOB, what a calibration reads",
        ("ALTER TABLE points ADD COLUMN calibration_f64 BLOB",),
        binary_points,
    ),
    Migration(
        7,
        "calibrations: the report's per-point entries as columns of numbers (report_points.py)",
        ("ALTER TABLE calibrations ADD COLUMN points BLOB",),
    ),
    Migration(
        8,
        "points: the by-session index also holds what a calibration reads (a covering index)",
        (
            "DROP INDEX points_by_session",
            """CREATE INDEX points_by_session
                ON points (session_id, id, calibration_f64, temperatures_c)""",
        ),
    ),
)


def latest_version(migrations: Sequence[Migration] = MIGRATIONS) -> int:
    return migrations[-1].version if migrations else 0


def migrate(conn: sqlite3.Connection, migrations: Sequence[Migration] = MIGRATIONS) -> int:
    """Apply the migrations newer than the file's user_version; return the resulting version."""
    for expected, migration in enumerate(migrations, start=1):
        if migration.version != expected:
            raise StoreError(
                f"migration list is out of order: entry {expected} has version {migration.version}"
            )
    current = int(conn.execute("PRAGMA user_version").fetchone()[0])
    newest = latest_version(migrations)
    if current > newest:
        raise StoreError(
            f"the database has schema version {current} but this program knows only up to "
            f"{newest}: it was written by a newer aacmm-daemon; upgrade instead of downgrading"
        )
    for migration in migrations[current:]:
        conn.execute("BEGIN IMMEDIATE")
        try:
            for statement in migration.statements:
                conn.execute(statement)
            if migration.backfill is not None:
                migration.backfill(conn)
            conn.execute(f"PRAGMA user_version = {migration.version:d}")
            conn.execute("COMMIT")
        except BaseException as exc:
            if conn.in_transaction:
                conn.execute("ROLLBACK")
            if isinstance(exc, sqlite3.Error):
                raise StoreError(
                    f"schema migration {migration.version} ({migration.description}) failed, "
                    f"the database stays at version {current}: {exc}"
                ) from exc
            raise
        current = migration.version
    return current
