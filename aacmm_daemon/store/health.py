"""Is the database file ours, usable and not full? Checked at start-up, before anything is
written, so a truncated, foreign or read-only file is a clear error instead of a fresh empty
store or a daemon that starts and then fails every write.
"""

from __future__ import annotations

import sqlite3
from pathlib import Path

from aacmm_daemon.store.errors import StoreError

SQLITE_MAGIC = b"SQLite format 3\x00"
SQLITE_FULL = 13
APPLICATION_ID = 0x41434D4D
"""`PRAGMA application_id` of an aacmm-daemon store ("ACMM")."""
MOVE_AWAY = "move it away (or restore a backup) and start again to begin a new store"


def check_file(path: Path) -> bool:
    """Refuse a file that cannot be an SQLite database; True when there is no file yet (a new
    store). A 0-byte file is refused unless its write-ahead log holds data (SQLite recovers
    it): a store never stays empty once the daemon has opened it, so an empty file is a
    truncated one, and starting afresh on it would hide the loss."""
    if not path.exists():
        return True
    if path.is_dir():
        raise StoreError(f"cannot open the database {path}: it is a directory, not a file")
    try:
        size = path.stat().st_size
        with path.open("rb") as file:
            head = file.read(len(SQLITE_MAGIC))
    except OSError as exc:
        raise StoreError(f"cannot read the database {path}: {exc.strerror or exc}") from None
    if size == 0:
        wal = path.with_name(path.name + "-wal")
        if wal.exists() and wal.stat().st_size > 0:
            return False
        raise StoreError(
            f"the database {path} is empty (0 bytes): it was truncated or never written; "
            f"{MOVE_AWAY}"
        )
    if head != SQLITE_MAGIC:
        raise StoreError(f"{path} is not an SQLite database; {MOVE_AWAY}")
    return False


def check_owner(conn: sqlite3.Connection, path: Path, application_id: int | None) -> None:
    """Refuse a database of another program: another application id, or tables without a
    schema version of ours."""
    found = int(conn.execute("PRAGMA application_id").fetchone()[0])
    if application_id is not None and found not in (0, application_id):
        raise StoreError(
            f"{path} belongs to another program (SQLite application id {found:#010x}); {MOVE_AWAY}"
        )
    version = int(conn.execute("PRAGMA user_version").fetchone()[0])
    tables = conn.execute(
        "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name NOT LIKE 'sqlite_%'"
    ).fetchone()[0]
    if version == 0 and tables:
        raise StoreError(
            f"{path} is an SQLite database of another program (it has tables but no "
            f"aacmm-daemon schema version); {MOVE_AWAY}"
        )


def check_writable(conn: sqlite3.Connection, path: Path, application_id: int | None) -> None:
    """Write once at start-up (the application id, or a table created and rolled back), so a
    read-only file or directory stops the daemon now, not at the first capture."""
    try:
        conn.execute("BEGIN IMMEDIATE")
        if application_id is not None:
            conn.execute(f"PRAGMA application_id = {int(application_id)}")
        conn.execute("CREATE TABLE aacmm_write_probe (x)")
        conn.execute("DROP TABLE aacmm_write_probe")
        conn.execute("COMMIT")
    except sqlite3.Error as exc:
        if conn.in_transaction:
            conn.execute("ROLLBACK")
        if is_full(exc):
            raise StoreError(f"the disk holding {path} is full: {exc}") from None
        raise StoreError(
            f"the database {path} cannot be written ({exc}): check that the file, its "
            "directory and the -wal and -shm files beside it belong to the daemon's user and "
            "are writable, and that the file system is not mounted read-only"
        ) from None


def is_full(exc: BaseException | None) -> bool:
    """Whether `exc` (or what caused it) is SQLite's 'database or disk is full'."""
    while exc is not None:
        code = getattr(exc, "sqlite_errorcode", None)  # absent on errors raised by Python code
        if isinstance(exc, sqlite3.Error) and code is not None and code & 0xFF == SQLITE_FULL:
            return True
        exc = exc.__cause__
    return False
