"""The SQLite writing connection with the thread and queue that serve it; and the reader
connection with its own thread and queue.

A single writer never waits on a lock, so every write of the daemon goes through the one writing
connection, in queue order. Reads use the reader connection (WAL lets it read while the writer
commits): a long list never delays the durable storage of a trigger or a capture queued behind
it. A blocking call runs its job on the calling thread when nothing else is queued for or
running on that connection (for a write: no other write pending, so queue order holds), else
the connection's thread runs it in queue order; each connection has a lock that keeps it to
one thread at a time. Running it here spares two thread wake-ups, a hand-off to a sleeping
thread and back (0.2 ms on an idle machine, more on a busy one). A read sees every write whose
call has returned. Write jobs that are queued together share one transaction (group commit):
each job runs inside its own SAVEPOINT, so a failing job is rolled back alone, and nobody is
answered before the COMMIT that makes their write durable has returned.
"""

from __future__ import annotations

import contextlib
import queue
import sqlite3
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Concatenate, ParamSpec, TypeVar

from aacmm_daemon.store import health
from aacmm_daemon.store.errors import StoreClosedError, StoreError, StoreFullError
from aacmm_daemon.store.migrations import Migration, migrate
from aacmm_daemon.store.transaction import Job, run_transaction, translate

P = ParamSpec("P")
T = TypeVar("T")
U = TypeVar("U")

BATCH_LIMIT = 64


@dataclass(frozen=True)
class DatabaseStats:
    """Counters kept by the owner thread; reading them never touches the queue."""

    writes: int
    commits: int
    failed_jobs: int
    queue_depth: int
    read_queue_depth: int
    last_commit_ms: float
    full: bool
    """The last write failed because the disk (or size limit) is full; cleared by a commit."""
    full_errors: int


_STOP = object()


def then(future: Future[T], fn: Callable[[T], U]) -> Future[U]:
    """A Future of ``fn(result)``, done when ``future`` is (with its exception, or fn's), on
    the thread that completes ``future``: a write's follow-up without a thread that waits."""
    chained: Future[U] = Future()

    def settle(done: Future[T]) -> None:
        try:
            chained.set_result(fn(done.result()))
        except BaseException as exc:
            chained.set_exception(exc)

    future.add_done_callback(settle)
    return chained


class Database:
    """Owner thread, job queue and connection; `read`/`write` block until the job is done."""

    def __init__(
        self,
        path: Path,
        migrations: Sequence[Migration],
        *,
        busy_timeout_ms: int = 5000,
        batch_limit: int = BATCH_LIMIT,
        application_id: int | None = None,
    ) -> None:
        self.path = Path(path)
        self._application_id = application_id
        self._full = False
        self._full_errors = 0
        self._migrations = tuple(migrations)
        self._busy_timeout_ms = busy_timeout_ms
        self._batch_limit = batch_limit
        self._queue: queue.SimpleQueue[Job | object] = queue.SimpleQueue()
        self._reads: queue.SimpleQueue[Job | object] = queue.SimpleQueue()
        self._reading = threading.Lock()
        """Held by whichever thread uses the reader connection (the reader thread or a caller)."""
        self._reader_conn: sqlite3.Connection | None = None
        self._writing = threading.Lock()
        """Held by whichever thread uses the writing connection (the writer thread or a caller)."""
        self._writer_conn: sqlite3.Connection | None = None
        self._pending_writes = 0
        """Write jobs queued or running (under `_lock`): a write runs here only when none is."""
        self._lock = threading.Lock()
        self._closed = False
        self._writes = 0
        self._commits = 0
        self._failed = 0
        self._last_commit_ms = 0.0
        self.schema_version = 0
        opened: Future[int] = Future()
        self._thread = threading.Thread(
            target=self._run, args=(opened,), name=f"store:{self.path.name}", daemon=True
        )
        self._thread.start()
        try:
            self.schema_version = opened.result()
        except BaseException:
            self._thread.join()
            self._closed = True
            raise
        reader_ready: Future[int] = Future()
        self._reader = threading.Thread(
            target=self._run_reader,
            args=(reader_ready,),
            name=f"store-reader:{self.path.name}",
            daemon=True,
        )
        self._reader.start()
        try:
            reader_ready.result()
        except BaseException:
            self.close()
            raise

    @property
    def closed(self) -> bool:
        return self._closed

    def read(
        self, fn: Callable[Concatenate[sqlite3.Connection, P], T], *args: P.args, **kwargs: P.kwargs
    ) -> T:
        """Run `fn(connection, ...)` on the reader connection and return its result: here when
        that connection is free and no read is queued, else on the reader thread."""
        job = Job(fn, args, kwargs, write=False)
        if self._reads.empty() and self._reading.acquire(blocking=False):
            try:
                with self._lock:
                    conn = None if self._closed else self._reader_conn
                if conn is None:
                    raise StoreClosedError(f"the store {self.path} is closed")
                self._run_here(conn, job)
            finally:
                self._reading.release()
            return job.future.result()
        return self._enqueue(job, self._reads).result()

    def write(
        self, fn: Callable[Concatenate[sqlite3.Connection, P], T], *args: P.args, **kwargs: P.kwargs
    ) -> T:
        """Like `read`, on the writing connection: here when no other write is queued or
        running, else on the writer thread after those; returns once the transaction holding
        the write has committed."""
        job = Job(fn, args, kwargs, write=True)
        with self._lock:
            if self._closed or self._writer_conn is None:
                raise StoreClosedError(f"the store {self.path} is closed")
            here = self._pending_writes == 0 and self._writing.acquire(blocking=False)
            self._pending_writes += 1
            if not here:
                self._queue.put(job)
        if here:
            try:
                self._run_here(self._writer_conn, job)
            finally:
                self._written(1)
                self._writing.release()
        return job.future.result()

    def _run_here(self, conn: sqlite3.Connection, job: Job) -> None:
        """One job as a batch of its own on this thread; should the thread be interrupted in
        it (KeyboardInterrupt), its transaction is rolled back, not left open for the next."""
        try:
            self._run_batch(conn, [job])
        except BaseException:
            if conn.in_transaction:
                with contextlib.suppress(sqlite3.Error):
                    conn.execute("ROLLBACK")
            raise

    def submit_write(
        self, fn: Callable[Concatenate[sqlite3.Connection, P], T], *args: P.args, **kwargs: P.kwargs
    ) -> Future[T]:
        """`write` without waiting: the Future is done once the write has committed (its
        callbacks then run on the writer thread)."""
        return self._enqueue(Job(fn, args, kwargs, write=True), self._queue)

    def _written(self, count: int) -> None:
        with self._lock:
            self._pending_writes -= count

    def stats(self) -> DatabaseStats:
        return DatabaseStats(
            writes=self._writes,
            commits=self._commits,
            failed_jobs=self._failed,
            queue_depth=self._queue.qsize(),
            read_queue_depth=self._reads.qsize(),
            last_commit_ms=self._last_commit_ms,
            full=self._full,
            full_errors=self._full_errors,
        )

    def close(self) -> None:
        """Serve everything queued so far, then close the connections and stop the threads."""
        with self._lock:
            if not self._closed:
                self._closed = True
                self._queue.put(_STOP)
                self._reads.put(_STOP)
        for thread in (self._thread, getattr(self, "_reader", None)):
            if thread is not None and thread is not threading.current_thread():
                thread.join()

    def _enqueue(self, job: Job, jobs: queue.SimpleQueue[Job | object]) -> Future[Any]:
        with self._lock:
            if self._closed:
                raise StoreClosedError(f"the store {self.path} is closed")
            self._pending_writes += job.write
            jobs.put(job)
        return job.future

    def _open(self) -> sqlite3.Connection:
        """A connection for the threads that hold its lock (autocommit; rows by column name)."""
        conn = sqlite3.connect(
            self.path,
            isolation_level=None,
            check_same_thread=False,
            timeout=self._busy_timeout_ms / 1000,
        )
        conn.row_factory = sqlite3.Row
        return conn

    def _settings(self, conn: sqlite3.Connection) -> None:
        conn.execute("PRAGMA synchronous = FULL")
        conn.execute("PRAGMA foreign_keys = ON")
        conn.execute(f"PRAGMA busy_timeout = {int(self._busy_timeout_ms)}")

    def _run_reader(self, ready: Future[int]) -> None:
        try:
            conn = self._open()
            self._settings(conn)
            conn.execute("PRAGMA query_only = ON")
        except sqlite3.Error as exc:
            ready.set_exception(StoreError(f"cannot open the database {self.path}: {exc}"))
            return
        self._reader_conn = conn
        ready.set_result(0)
        try:
            self._serve(conn, self._reads, self._reading)
        finally:
            self._fail_pending(self._reads)
            with self._reading:
                self._reader_conn = None
                conn.close()

    def _connect(self) -> sqlite3.Connection:
        """Open the file after checking it is (or will be) a writable store of ours."""
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"cannot create {self.path.parent}: {exc.strerror or exc}") from None
        health.check_file(self.path)
        conn = self._open()
        try:
            health.check_owner(conn, self.path, self._application_id)
            health.check_writable(conn, self.path, self._application_id)
        except BaseException:
            conn.close()
            raise
        mode = conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
        if str(mode).lower() != "wal":
            conn.close()
            raise StoreError(f"{self.path}: the file system does not support SQLite WAL mode")
        self._settings(conn)
        return conn

    def _run(self, opened: Future[int]) -> None:
        try:
            conn = self._connect()
        except sqlite3.Error as exc:
            opened.set_exception(StoreError(f"cannot open the database {self.path}: {exc}"))
            return
        except Exception as exc:
            opened.set_exception(exc)
            return
        try:
            try:
                version = migrate(conn, self._migrations)
            except Exception as exc:
                opened.set_exception(translate(exc))
                return
            self._writer_conn = conn
            opened.set_result(version)
            self._serve(conn, self._queue, self._writing)
        finally:
            with self._lock:
                if not self._closed:
                    self._closed = True
                    self._reads.put(_STOP)
            self._fail_pending(self._queue)
            with self._writing:
                self._writer_conn = None
                with contextlib.suppress(sqlite3.Error):
                    conn.execute("PRAGMA optimize")
                conn.close()

    def _serve(
        self,
        conn: sqlite3.Connection,
        jobs: queue.SimpleQueue[Job | object],
        using: threading.Lock,
    ) -> None:
        """Run the queued jobs, a batch at a time, holding the connection's lock; the jobs
        that queue while a caller holds it join the batch."""
        while True:
            first = jobs.get()
            if first is _STOP:
                return
            with using:
                batch, stop = self._batch(first, jobs)  # type: ignore[arg-type]
                self._run_batch(conn, batch)
            if batch[0].write:
                self._written(len(batch))
            if stop:
                return

    def _batch(self, first: Job, jobs: queue.SimpleQueue[Job | object]) -> tuple[list[Job], bool]:
        batch: list[Job] = [first]
        while len(batch) < self._batch_limit:
            try:
                job = jobs.get_nowait()
            except queue.Empty:
                break
            if job is _STOP:
                return batch, True
            batch.append(job)  # type: ignore[arg-type]
        return batch, False

    def _run_batch(self, conn: sqlite3.Connection, batch: list[Job]) -> None:
        """One transaction of `batch`; the counters are set before anyone is answered."""
        done = run_transaction(conn, batch)
        if done.lost is not None:
            if isinstance(done.lost, StoreFullError):
                self._note_full()
            self._failed += len(batch)
            for job in batch:
                job.future.set_exception(done.lost)
            return
        if done.commit_ms is not None:
            self._full = False
            self._commits += 1
            self._last_commit_ms = done.commit_ms
        for job, value, error in done.outcomes:
            if isinstance(error, StoreFullError):
                self._note_full()
            if error is not None:
                self._failed += 1
                job.future.set_exception(error)
            else:
                if job.write:
                    self._writes += 1
                job.future.set_result(value)

    def _note_full(self) -> None:
        self._full = True
        self._full_errors += 1

    def _fail_pending(self, jobs: queue.SimpleQueue[Job | object]) -> None:
        while True:
            try:
                job = jobs.get_nowait()
            except queue.Empty:
                return
            if isinstance(job, Job):
                job.future.set_exception(StoreClosedError(f"the store {self.path} was closed"))
