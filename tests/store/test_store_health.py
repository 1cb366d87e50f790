"""Store health: truncated, foreign and read-only files are refused at start-up with a message
that says what to do; a full disk is a typed error, remembered until a write succeeds."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from aacmm_daemon.store import Store, StoreError, StoreFullError
from aacmm_daemon.store.health import APPLICATION_ID

NOBODY = 65534


def test_a_new_store_is_stamped_and_reopens(tmp_path: Path) -> None:
    path = tmp_path / "new" / "aacmm.sqlite3"
    with Store(path) as store:
        store.create_session("first")
    with Store(path) as store:
        assert [s.name for s in store.sessions()] == ["first"]
        assert store.state() == "ok"
    with sqlite3.connect(path) as conn:
        assert conn.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID


def test_an_empty_file_is_refused_not_silently_made_a_fresh_store(tmp_path: Path) -> None:
    path = tmp_path / "aacmm.sqlite3"
    path.touch()
    with pytest.raises(StoreError, match=r"empty \(0 bytes\).*move it away"):
        Store(path)
    assert path.stat().st_size == 0


def test_files_that_are_not_our_database_are_refused_untouched(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.sqlite3"
    garbage.write_bytes(b"this is a text file, not a database\n" * 10)
    with pytest.raises(StoreError, match="not an SQLite database"):
        Store(garbage)
    foreign = tmp_path / "foreign.sqlite3"
    with sqlite3.connect(foreign) as conn:
        conn.execute("CREATE TABLE invoices (id INTEGER)")
    before = foreign.read_bytes()
    with pytest.raises(StoreError, match="another program"):
        Store(foreign)
    assert foreign.read_bytes() == before
    other_app = tmp_path / "other-app.sqlite3"
    with sqlite3.connect(other_app) as conn:
        conn.execute("PRAGMA application_id = 1234")
        conn.execute("PRAGMA user_version = 2")
    with pytest.raises(StoreError, match="application id"):
        Store(other_app)
    with pytest.raises(StoreError, match="is a directory"):
        Store(tmp_path)


def test_a_store_written_before_the_application_id_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "aacmm.sqlite3"
    with Store(path) as store:
        store.create_session("legacy")
    with sqlite3.connect(path) as conn:
        conn.execute("PRAGMA application_id = 0")
    with Store(path) as store:
        assert [s.name for s in store.sessions()] == ["legacy"]


def _open_as_other_user(path: Path) -> subprocess.CompletedProcess[str]:
    """Open the store in a child process that cannot write `path` (root ignores modes, so as
    root the child drops to nobody, once it has imported what it needs)."""
    script = (
        "import os, sys\n"
        "from aacmm_daemon.store import Store, StoreError\n"
        f"if os.getuid() == 0: os.setgid({NOBODY}); os.setuid({NOBODY})\n"
        "try:\n"
        "    Store(sys.argv[1]).close()\n"
        "except StoreError as exc:\n"
        "    print(exc); sys.exit(3)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    return subprocess.run(
        [sys.executable, "-c", script, str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
        check=False,
    )


def test_a_read_only_store_is_an_error_at_start_up() -> None:
    # pytest's tmp_path sits under a 0700 directory the other user cannot traverse.
    with tempfile.TemporaryDirectory() as scratch:
        _read_only_store(Path(scratch))


def _read_only_store(tmp_path: Path) -> None:
    tmp_path.chmod(0o777)
    path = tmp_path / "aacmm.sqlite3"
    with Store(path) as store:
        store.create_session("kept")
    path.chmod(0o444)
    for leftover in tmp_path.glob("aacmm.sqlite3-*"):
        leftover.unlink()
    result = _open_as_other_user(path)
    assert result.returncode == 3, result.stderr
    assert "cannot be written" in result.stdout
    tmp_path.chmod(0o555)
    try:
        result = _open_as_other_user(path)
        assert result.returncode == 3, result.stderr
    finally:
        tmp_path.chmod(0o755)


def _limit_pages(store: Store, pages: int) -> None:
    """SQLite's own size limit gives the same SQLITE_FULL as a full disk."""
    store._db.write(lambda conn: conn.execute(f"PRAGMA max_page_count = {pages}").fetchone())


def test_a_full_disk_is_a_typed_error_remembered_until_a_write_succeeds(tmp_path: Path) -> None:
    with Store(tmp_path / "aacmm.sqlite3") as store:
        session = store.create_session("full")
        _limit_pages(store, store._db.read(lambda c: c.execute("PRAGMA page_count").fetchone()[0]))
        with pytest.raises(StoreFullError, match="full"):
            store.create_session("x" * 20000)
        assert store.state() == "full"
        assert store.stats()["full"] == 1 and store.stats()["disk_full_errors"] >= 1
        assert [s.id for s in store.sessions()] == [session.id]
        _limit_pages(store, 1 << 30)
        store.create_session("after")
        assert store.state() == "ok"
