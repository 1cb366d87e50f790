"""`Store`: the daemon's persistence, a thread-safe facade over the database (database.py).

Every method but `add_trigger` (which answers with a Future, done on the writer thread) blocks
until its job has run (on the calling thread when the connection is free, else on the
connection's thread), and every write method returns only after its transaction has committed
with `synchronous=FULL`: a point whose `add_point` returned survives a crash of the process.
Arguments are checked here, in the caller's thread, so a job is only ever well-formed work (a
calibration's report, which names the parameter set its transaction adds, is checked in that
transaction). From asyncio code, call the methods through a thread (FastAPI runs plain
`def` routes in its pool already). Parameter sets, calibrations and verifications are
`History`'s methods (store/history.py).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import Future
from pathlib import Path
from types import TracebackType
from typing import Any

from aacmm_daemon.store import boots, probes, sessions, values
from aacmm_daemon.store.boots import BootKey, BootRecord
from aacmm_daemon.store.database import Database, then
from aacmm_daemon.store.errors import InvalidRecordError
from aacmm_daemon.store.health import APPLICATION_ID
from aacmm_daemon.store.history import History
from aacmm_daemon.store.migrations import MIGRATIONS
from aacmm_daemon.store.records import (
    CalibrationPoints,
    PointRecord,
    Probe,
    Session,
    StoredPoint,
)

MAX_ARTEFACT_BYTES = 16 * 1024
"""An artefact is a few dimensions in mm; every session list carries it, so it stays small."""


class Store(History):
    """SQLite persistence owned by one thread; see the module docstring for the guarantees."""

    def __init__(
        self,
        path: Path | str,
        *,
        clock: Callable[[], float] = time.time,
        busy_timeout_ms: int = 5000,
    ) -> None:
        self._clock = clock
        self._db = Database(
            Path(path),
            MIGRATIONS,
            busy_timeout_ms=busy_timeout_ms,
            application_id=APPLICATION_ID,
        )
        self._counts_lock = threading.Lock()
        try:
            self._points = self._db.read(sessions.count_points)
            self._sessions = self._db.read(sessions.count_sessions)
        except BaseException:
            self._db.close()
            raise

    @property
    def path(self) -> Path:
        return self._db.path

    @property
    def schema_version(self) -> int:
        return self._db.schema_version

    @property
    def closed(self) -> bool:
        return self._db.closed

    def close(self) -> None:
        """Finish the queued work, then close the database. Later calls raise StoreClosedError."""
        self._db.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    def stats(self) -> dict[str, int | float]:
        """Counters for metrics; answered from memory, never queued behind the writes."""
        db = self._db.stats()
        with self._counts_lock:
            points, session_count = self._points, self._sessions
        return {
            "writes": db.writes,
            "commits": db.commits,
            "failed_jobs": db.failed_jobs,
            "queue_depth": db.queue_depth,
            "read_queue_depth": db.read_queue_depth,
            "points": points,
            "sessions": session_count,
            "last_commit_ms": db.last_commit_ms,
            "schema_version": self.schema_version,
            "full": int(db.full),
            "disk_full_errors": db.full_errors,
        }

    def state(self) -> str:
        """'ok', 'full' (the last write found the disk full) or 'closed'; from memory."""
        if self.closed:
            return "closed"
        return "full" if self._db.stats().full else "ok"

    def _count(self, *, points: int = 0, session_count: int = 0) -> None:
        with self._counts_lock:
            self._points += points
            self._sessions += session_count

    # Sessions

    def create_session(
        self, name: str, kind: str = "free", artefact: Mapping[str, Any] | None = None
    ) -> Session:
        """`kind` is free text (free, reference, cone, length_bar, sphere, ...)."""
        artefact_json = (
            None
            if artefact is None
            else values.dump_json("artefact", values.mapping("artefact", artefact))
        )
        if artefact_json is not None and len(artefact_json.encode()) > MAX_ARTEFACT_BYTES:
            raise InvalidRecordError(
                f"the artefact is {len(artefact_json.encode())} bytes as JSON, more than the "
                f"{MAX_ARTEFACT_BYTES} an artefact description may take"
            )
        session = self._db.write(
            sessions.create_session,
            self._clock,
            values.text("name", name),
            values.text("kind", kind),
            artefact_json,
        )
        self._count(session_count=1)
        return session

    def sessions(self, after: int = 0, limit: int | None = None) -> list[Session]:
        """Sessions with an id above `after`, oldest first; at most `limit` (None: all)."""
        return self._db.read(sessions.list_sessions, *values.page(after, limit))

    def session(self, session_id: int) -> Session | None:
        return self._db.read(sessions.get_session, values.integer("session_id", session_id))

    def close_session(self, session_id: int) -> Session | None:
        """The closed session, or None if there is no such session. Closing again is harmless."""
        return self._db.write(
            sessions.close_session, self._clock, values.integer("session_id", session_id)
        )

    def open_session(self) -> Session | None:
        """The newest session not yet closed: the one probe triggers go to."""
        return self._db.read(sessions.open_session)

    # Points

    def add_point(self, session_id: int, record: PointRecord | Mapping[str, Any]) -> StoredPoint:
        """Store one point, durably. A repeated (boot_id, event_id) returns the stored point.

        Raises MissingRecordError for an unknown session, ConflictError for a closed one.
        """
        return self.add_points_many(session_id, [record])[0]

    def add_points_many(
        self, session_id: int, records: Iterable[PointRecord | Mapping[str, Any]]
    ) -> list[StoredPoint]:
        """Store many points in one transaction: all of them or, on any error, none."""
        checked = [PointRecord.coerce(record) for record in records]
        stored, new = self._db.write(
            sessions.add_points, self._clock, values.integer("session_id", session_id), checked
        )
        self._count(points=new)
        return stored

    def add_trigger(self, record: PointRecord | Mapping[str, Any]) -> Future[StoredPoint | None]:
        """Store a probe trigger's point in the open session in one durable transaction, or,
        with no session open, note the trigger delivered. The one write that does not wait:
        the Future is done (on the writer thread) once committed, with the stored point or
        None, so the trigger can be announced from there without a thread waiting for it."""

        def counted(outcome: tuple[StoredPoint | None, int]) -> StoredPoint | None:
            self._count(points=outcome[1])
            return outcome[0]

        job = self._db.submit_write(sessions.add_trigger, self._clock, PointRecord.coerce(record))
        return then(job, counted)

    def points(
        self, session_id: int, after: int = 0, limit: int | None = None
    ) -> list[StoredPoint] | None:
        """The session's points in capture order (ids above `after`, at most `limit`), or None
        if there is no such session."""
        return self._db.read(
            sessions.list_points,
            values.integer("session_id", session_id),
            *values.page(after, limit),
        )

    def calibration_session(self, session_id: int) -> tuple[Session, CalibrationPoints] | None:
        """The session and its points as a calibration reads them (ids, joint angles and
        references as arrays, from one light query), or None if there is no such session."""
        return self._db.read(sessions.calibration_session, values.integer("session_id", session_id))

    def delivered_events(self) -> dict[BootKey, int]:
        """The highest stored probe-event id per arm boot (serial, boot_id), so a restarted
        daemon can ask the arm for the triggers it fired while it was down, and for no other."""
        return self._db.read(boots.delivered_events)

    def record_boot(self, boot_id: int, t0_ticks: int, serial: str) -> int:
        """Durably note first contact with an arm boot at device clock ``t0_ticks``.

        Meeting the boot again keeps the first T0 (the host has owned its events since then);
        returns the T0 kept.
        """
        boot = values.integer("boot_id", boot_id)
        t0 = values.integer("t0_ticks", t0_ticks)
        if boot < 0 or t0 < 0:
            raise InvalidRecordError(
                f"boot_id and t0_ticks must not be negative, got {boot} and {t0}"
            )
        return self._db.write(
            boots.record_boot, self._clock, boot, t0, values.text("serial", serial, empty=True)
        )

    def known_boots(self) -> dict[BootKey, BootRecord]:
        """{(serial, boot_id): (T0 ticks, highest stored trigger id)}, None where unknown: what
        the link needs at start-up to own every event of a boot from its first contact on,
        restarts of the daemon included (SPEC section 11.2)."""
        return self._db.read(boots.known_boots)

    def point(self, session_id: int, point_id: int) -> StoredPoint | None:
        return self._db.read(
            sessions.get_point,
            values.integer("session_id", session_id),
            values.integer("point_id", point_id),
        )

    def delete_point(self, session_id: int, point_id: int) -> bool:
        deleted = self._db.write(
            sessions.delete_point,
            values.integer("session_id", session_id),
            values.integer("point_id", point_id),
        )
        if deleted:
            self._count(points=-1)
        return deleted

    def annotate_point(
        self, session_id: int, point_id: int, note: str | None
    ) -> StoredPoint | None:
        """Replace the point's note (None clears it); None if there is no such point."""
        return self._db.write(
            sessions.annotate_point,
            values.integer("session_id", session_id),
            values.integer("point_id", point_id),
            values.optional_text("note", note),
        )

    # Probes

    def add_probe(
        self,
        name: str,
        offset_mm: Sequence[float],
        ball_diameter_mm: float,
        axis: Sequence[float] | None = None,
    ) -> Probe:
        """Add a probe, or update the one of that name (axis None: frame 6's z axis)."""
        diameter = values.real("ball_diameter_mm", ball_diameter_mm)
        if diameter < 0:
            raise InvalidRecordError(f"ball_diameter_mm must not be negative, got {diameter}")
        return self._db.write(
            probes.add_probe,
            self._clock,
            values.text("name", name),
            values.vector("offset_mm", offset_mm, 3),
            diameter,
            None if axis is None else values.vector("axis", axis, 3),
        )

    def probes(self, after: str = "", limit: int | None = None) -> list[Probe]:
        """Probes named after `after`, by name; at most `limit` (None: all)."""
        return self._db.read(
            probes.list_probes, values.text("after", after, empty=True), values.limit(limit)
        )

    def probe(self, name: str) -> Probe | None:
        return self._db.read(probes.get_probe, values.text("name", name))

    def set_active_probe(self, name: str) -> Probe | None:
        """Select the probe in use; None if the library has no probe of that name."""
        return self._db.write(probes.set_active_probe, values.text("name", name))

    def active_probe(self) -> Probe | None:
        return self._db.read(probes.active_probe)
