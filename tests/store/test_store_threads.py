"""The owner thread: concurrent callers, group commit, errors crossing threads, close."""

from __future__ import annotations

import sqlite3
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
from waiting import wait_for as poll

from aacmm_daemon.store import PointRecord, Store, StoreClosedError, StoreError
from aacmm_daemon.store.database import Database
from aacmm_daemon.store.migrations import Migration

MakeRecord = Callable[..., PointRecord]
SCHEMA = [Migration(1, "a table", ("CREATE TABLE t (x INTEGER NOT NULL UNIQUE)",))]


class Boom(Exception):
    """A caller-defined error, to check it crosses from the owner thread unchanged."""


def _insert(conn: sqlite3.Connection, x: int) -> int:
    conn.execute("INSERT INTO t (x) VALUES (?)", (x,))
    return x


def _insert_then_fail(conn: sqlite3.Connection, x: int) -> int:
    conn.execute("INSERT INTO t (x) VALUES (?)", (x,))
    raise Boom(f"job {x} failed after writing")


def _values(conn: sqlite3.Connection) -> list[int]:
    return [x for (x,) in conn.execute("SELECT x FROM t ORDER BY x")]


def _wait_for(condition: Callable[[], bool]) -> None:
    poll(condition, 10.0, "the queue")


def test_threads_adding_points_at_once_all_land(store: Store, make_record: MakeRecord) -> None:
    sessions = [store.create_session(f"s{i}").id for i in range(2)]

    def capture(worker: int) -> list[int]:
        session = sessions[worker % 2]
        events = range(1000 * worker, 1000 * worker + 40)
        records = [make_record(seq=i % 256, source="trigger", event_id=i) for i in events]
        return [store.add_point(session, record).id for record in records]

    with ThreadPoolExecutor(max_workers=6) as pool:
        returned = [point_id for ids in pool.map(capture, range(6)) for point_id in ids]
    assert len(set(returned)) == 240
    stored = [p.id for s in sessions for p in store.points(s)]  # type: ignore[union-attr]
    assert sorted(stored) == sorted(returned)
    assert store.stats()["points"] == 240
    assert sum(store.session(s).point_count for s in sessions) == 240  # type: ignore[union-attr]


@pytest.mark.parametrize("held_by", ["the writer thread", "a caller"])
def test_queued_writes_share_a_commit_and_a_failure_stays_alone(
    db_path: Path, held_by: str
) -> None:
    """Writes queued while the writing connection is busy commit together, whether the writer
    thread holds it (a queued write) or a caller running its write itself (the writer thread
    then waits for it with the first write, and the rest join that batch)."""
    database = Database(db_path, SCHEMA)
    started, gate = threading.Event(), threading.Event()

    def hold_the_connection(conn: sqlite3.Connection) -> None:
        started.set()
        gate.wait(10)

    hold = database.submit_write if held_by == "the writer thread" else database.write
    blocker = threading.Thread(target=hold, args=(hold_the_connection,))
    blocker.start()
    assert started.wait(10)
    outcomes: dict[int, object] = {}

    def submit(x: int) -> None:
        job = _insert_then_fail if x == 3 else _insert
        try:
            outcomes[x] = database.write(job, x)
        except Exception as exc:
            outcomes[x] = exc

    writers = [threading.Thread(target=submit, args=(x,)) for x in range(6)]
    for writer in writers:
        writer.start()
    waiting = 6 if held_by == "the writer thread" else 5
    _wait_for(lambda: database.stats().queue_depth == waiting)
    gate.set()
    for thread in (blocker, *writers):
        thread.join()
    assert isinstance(outcomes.pop(3), Boom)
    assert outcomes == {x: x for x in (0, 1, 2, 4, 5)}
    assert database.read(_values) == [0, 1, 2, 4, 5]
    stats = database.stats()
    assert (stats.writes, stats.commits, stats.failed_jobs) == (6, 2, 1)  # the holder's too
    database.close()


def test_a_job_alone_in_its_transaction_fails_alone_and_the_next_commits(db_path: Path) -> None:
    """A lone job runs without a savepoint: its failure rolls the transaction back, keeps the
    job's own error, and leaves nothing half-written for the next transaction."""
    database = Database(db_path, SCHEMA)
    with pytest.raises(Boom, match="job 7 failed after writing"):
        database.write(_insert_then_fail, 7)
    stats = database.stats()
    assert (stats.writes, stats.commits, stats.failed_jobs) == (0, 0, 1)
    assert database.submit_write(_insert, 8).result() == 8
    assert database.read(_values) == [8]
    assert database.stats().commits == 1
    database.close()


def test_sqlite_errors_become_store_errors(db_path: Path) -> None:
    database = Database(db_path, SCHEMA)
    database.write(_insert, 1)
    with pytest.raises(StoreError, match=r"database refused the write.*UNIQUE"):
        database.write(_insert, 1)
    with pytest.raises(StoreError, match=r"database error.*no such table"):
        database.read(lambda conn: conn.execute("SELECT * FROM missing").fetchall())
    assert database.read(_values) == [1]
    database.close()


def test_writes_after_close_raise_a_clear_error(db_path: Path, make_record: MakeRecord) -> None:
    store = Store(db_path)
    session = store.create_session("s")
    store.close()
    assert store.closed
    with pytest.raises(StoreClosedError, match="is closed"):
        store.add_point(session.id, make_record())
    with pytest.raises(StoreClosedError):
        store.sessions()
    store.close()
    assert store.stats()["sessions"] == 1


def test_close_drains_queued_work_and_never_strands_a_caller(
    db_path: Path, make_record: MakeRecord
) -> None:
    store = Store(db_path)
    session = store.create_session("s").id
    acknowledged: list[int] = []
    refused = threading.Event()

    def keep_writing(worker: int) -> None:
        for i in range(10_000):
            try:
                point = store.add_point(session, make_record(seq=i, note=f"worker {worker}"))
            except StoreClosedError:
                refused.set()
                return
            acknowledged.append(point.id)

    writers = [threading.Thread(target=keep_writing, args=(w,)) for w in range(3)]
    for writer in writers:
        writer.start()
    _wait_for(lambda: len(acknowledged) >= 30)
    store.close()
    for writer in writers:
        writer.join(timeout=10)
        assert not writer.is_alive()
    assert refused.is_set()
    with Store(db_path) as reopened:
        stored = {p.id for p in reopened.points(session)}  # type: ignore[union-attr]
    assert stored == set(acknowledged)


def test_reads_are_not_queued_behind_writes(db_path: Path) -> None:
    """A read runs on its own thread while the writer is busy, and sees every write that has
    returned."""
    database = Database(db_path, SCHEMA)
    database.write(_insert, 1)
    started, gate = threading.Event(), threading.Event()

    def hold_the_writer(conn: sqlite3.Connection) -> None:
        started.set()
        gate.wait(10)

    blocker = threading.Thread(target=database.write, args=(hold_the_writer,))
    blocker.start()
    assert started.wait(10)
    try:
        assert database.read(_values) == [1]
    finally:
        gate.set()
        blocker.join()
    with pytest.raises(StoreError):
        database.read(_insert, 2)  # the reader's connection is query-only
    database.close()


def test_a_read_runs_on_the_calling_thread_when_the_reader_is_free(db_path: Path) -> None:
    """No hand-off when nothing uses the reader connection; while something does, a read
    waits its turn on the reader thread."""
    database = Database(db_path, SCHEMA)
    database.write(_insert, 1)
    assert database.read(lambda conn: threading.current_thread().name) == "MainThread"
    queued = threading.Event()
    enqueue = database._enqueue

    def noting(*args: Any) -> Any:
        found = enqueue(*args)
        queued.set()
        return found

    database._enqueue = noting  # type: ignore[method-assign]
    with ThreadPoolExecutor(max_workers=1) as pool:
        with database._reading:
            waiting = pool.submit(database.read, lambda conn: threading.current_thread().name)
            assert queued.wait(10) and not waiting.done()
        assert waiting.result(10).startswith("store-reader:")
    assert database.read(_values) == [1]
    database.close()
    with pytest.raises(StoreClosedError):
        database.read(_values)


def test_reads_from_many_threads_while_writing_see_whole_commits(db_path: Path) -> None:
    database = Database(db_path, SCHEMA)
    stop = threading.Event()

    def write_pairs() -> None:
        for x in range(0, 400, 2):
            database.write(lambda conn, x=x: (_insert(conn, x), _insert(conn, x + 1)))
        stop.set()

    def read_until_done() -> int:
        reads = 0
        while not stop.is_set():
            values = database.read(_values)
            assert len(values) % 2 == 0 and values == list(range(len(values)))
            reads += 1
        return reads

    writer = threading.Thread(target=write_pairs)
    with ThreadPoolExecutor(max_workers=4) as pool:
        readers = [pool.submit(read_until_done) for _ in range(4)]
        writer.start()
        writer.join(60)
        assert all(r.result(60) >= 1 for r in readers)
    assert database.read(_values) == list(range(400))
    database.close()


def test_a_job_interrupted_on_the_calling_thread_leaves_no_transaction_open(
    db_path: Path,
) -> None:
    database = Database(db_path, SCHEMA)

    def interrupted(conn: sqlite3.Connection, x: int | None = None) -> None:
        if x is not None:
            _insert(conn, x)
        _values(conn)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        database.write(interrupted, 1)
    with pytest.raises(KeyboardInterrupt):
        database.read(interrupted)
    database.write(_insert, 2)
    assert database.read(_values) == [2], "the interrupted write was rolled back"
    database.close()
