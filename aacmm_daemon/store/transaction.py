"""One transaction of queued jobs: how a batch runs, whichever thread runs it.

Jobs queued together share the transaction (group commit): each runs inside its own
SAVEPOINT, so a failing job is rolled back alone; a job alone in its transaction needs no
savepoint (a trigger's commit waits for two statements fewer). The caller answers the jobs
from the `Transaction` it gets back, once it has counted what happened.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

from aacmm_daemon.store import health
from aacmm_daemon.store.errors import ConflictError, StoreError, StoreFullError


@dataclass
class Job:
    """A function of the connection, its arguments, and the Future its caller waits on."""

    fn: Callable[..., Any]
    args: tuple[Any, ...]
    kwargs: dict[str, Any]
    write: bool
    future: Future[Any] = field(default_factory=Future)


@dataclass(frozen=True)
class Transaction:
    """What one transaction did: each job's value or error, or the error that lost it all."""

    outcomes: list[tuple[Job, Any, Exception | None]]
    commit_ms: float | None
    """How long the COMMIT of a write took; None when nothing was written."""
    lost: StoreError | None = None
    """The whole transaction was rolled back: every job fails with this."""


def translate(exc: Exception) -> Exception:
    """Turn sqlite3 errors into store errors; the caller's own exceptions pass unchanged."""
    if isinstance(exc, sqlite3.IntegrityError):
        return ConflictError(f"the database refused the write: {exc}")
    if health.is_full(exc):
        return StoreFullError(f"the disk holding the database is full, nothing was saved: {exc}")
    if isinstance(exc, sqlite3.Error):
        return StoreError(f"database error: {exc}")
    return exc


def run_transaction(conn: sqlite3.Connection, batch: list[Job]) -> Transaction:
    """Run `batch` in one transaction and commit it; nobody is answered here."""
    writing = any(job.write for job in batch)
    outcomes: list[tuple[Job, Any, Exception | None]] = []
    commit_ms = None
    try:
        conn.execute("BEGIN IMMEDIATE" if writing else "BEGIN")
        alone = len(batch) == 1
        for job in batch:
            outcomes.append(_run_job(conn, job, alone))
        if conn.in_transaction:  # not when the one job failed and rolled back
            started = time.perf_counter()
            conn.execute("COMMIT")
            if writing:
                commit_ms = (time.perf_counter() - started) * 1000.0
    except sqlite3.Error as exc:
        if conn.in_transaction:
            conn.execute("ROLLBACK")
        lost: StoreError = StoreError(
            f"the transaction could not be committed, nothing was saved: {exc}"
        )
        if health.is_full(exc):
            lost = StoreFullError(f"the disk holding the database is full: {exc}")
        return Transaction([], None, lost)
    return Transaction(outcomes, commit_ms)


def _run_job(conn: sqlite3.Connection, job: Job, alone: bool) -> tuple[Job, Any, Exception | None]:
    """One job inside its own savepoint, or, ``alone`` in its transaction, inside that; a lost
    transaction escapes to fail the batch."""
    if not alone:
        conn.execute("SAVEPOINT job")
    try:
        value = job.fn(conn, *job.args, **job.kwargs)
    except Exception as exc:
        if not conn.in_transaction:
            raise sqlite3.OperationalError(f"SQLite aborted the transaction: {exc}") from exc
        if alone:
            conn.execute("ROLLBACK")
        else:
            conn.execute("ROLLBACK TO job")
            conn.execute("RELEASE job")
        return job, None, translate(exc)
    if not alone:
        conn.execute("RELEASE job")
    return job, value, None
