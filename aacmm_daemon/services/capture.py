"""Putting points into sessions: every probe trigger, and on-demand captures of the live pose.

`record_trigger` is the pipeline's trigger sink. Its Future is done only once the point is
committed to the newest open session, so a trigger a client has seen on the stream is already
on disk, and it holds where the point went, which the pipeline hands on with the event.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass
from typing import TYPE_CHECKING

from aacmm_daemon.driver.points import StoredAt
from aacmm_daemon.services.errors import NoLivePointError
from aacmm_daemon.store import PointRecord, Store, StoredPoint, StoreError, then

if TYPE_CHECKING:
    from aacmm_daemon.driver import Point, TriggerEvent

log = logging.getLogger(__name__)

LIVE_WITHIN_S = 0.5
"""A live point is stale when the arm is not streaming or no frame came for this long; a
capture waits at most this long for a frame received after the request."""


@dataclass(frozen=True)
class CaptureStats:
    trigger_points: int
    triggers_without_session: int
    trigger_failures: int
    manual_points: int


def point_record(
    point: Point,
    source: str,
    *,
    event_id: int | None = None,
    boot_id: int | None = None,
    arm_serial: str | None = None,
    reference_mm: Sequence[float] | None = None,
    note: str | None = None,
    temperatures_c: Sequence[float | None] | None = None,
) -> PointRecord:
    return PointRecord(
        temperatures_c=None if temperatures_c is None else tuple(temperatures_c),
        source=source,
        seq=point.seq,
        counts=tuple(point.counts),
        q_deg=tuple(point.q_deg),
        device_time_us=point.device_time_us,
        host_time=point.host_time,
        x_mm=point.x_mm,
        y_mm=point.y_mm,
        z_mm=point.z_mm,
        parameter_set_id=point.parameter_set_id,
        flags=point.flags,
        ijk=tuple(point.ijk),
        event_id=event_id,
        boot_id=boot_id,
        arm_serial=arm_serial,
        reference_mm=None if reference_mm is None else tuple(reference_mm),
        note=note,
    )


class CaptureService:
    """Trigger sink and on-demand capture; `max_age_s` bounds how old 'the current pose' may be."""

    def __init__(
        self, store: Store, *, max_age_s: float = 1.0, clock: Callable[[], float] = time.time
    ) -> None:
        self._store = store
        self._max_age_s = max_age_s
        self._clock = clock
        self._lock = threading.Lock()
        self._trigger_points = 0
        self._without_session = 0
        self._failures = 0
        self._manual_points = 0
        self.temperatures: Callable[[], Sequence[float | None] | None] = lambda: None
        """The arm's latest temperatures, stamped on every stored point (the daemon sets it)."""

    def record_trigger(self, event: TriggerEvent) -> Future[StoredAt]:
        """Trigger sink: store the event's point in the open session before it is announced.

        One transaction finds the open session and stores the point, or notes the trigger
        delivered when none is open. The Future is done once that is committed, on the
        store's writer thread. A store failure is its exception: the pipeline then holds the
        trigger and offers it again, so no trigger is lost while the disk is full or busy.
        """
        record = point_record(
            event.point,
            "trigger",
            event_id=event.event_id,
            boot_id=event.boot_id,
            temperatures_c=self.temperatures(),
            arm_serial=event.serial,
        )
        try:
            job = self._store.add_trigger(record)
        except StoreError:
            self._count_failure()
            raise
        job.add_done_callback(self._note_failure)
        return then(job, self._stored_at)

    def _note_failure(self, job: Future[StoredPoint | None]) -> None:
        if isinstance(job.exception(), StoreError):
            self._count_failure()

    def _count_failure(self) -> None:
        with self._lock:
            self._failures += 1

    def _stored_at(self, point: StoredPoint | None) -> StoredAt:
        stored = StoredAt(None, None) if point is None else StoredAt(point.session_id, point.id)
        with self._lock:
            if stored.point_id is None:
                self._without_session += 1
            else:
                self._trigger_points += 1
        return stored

    def capture(
        self,
        session_id: int,
        point: Point | None,
        *,
        reference_mm: Sequence[float] | None = None,
        note: str | None = None,
    ) -> StoredPoint:
        """Store the live point (from `pipeline.latest()`) in a session, durably."""
        if point is None:
            raise NoLivePointError("the arm has not sent any point yet: is it connected?")
        age = self._clock() - point.host_time
        if age > self._max_age_s:
            raise NoLivePointError(
                f"the newest point from the arm is {age:.1f} s old (limit {self._max_age_s} s): "
                "the arm is not streaming"
            )
        record = point_record(
            point,
            "manual",
            reference_mm=reference_mm,
            note=note,
            temperatures_c=self.temperatures(),
        )
        stored = self._store.add_point(session_id, record)
        with self._lock:
            self._manual_points += 1
        return stored

    def capture_now(
        self,
        session_id: int,
        next_point: Callable[[float, float], Point | None],
        streaming: bool,
        *,
        reference_mm: Sequence[float] | None = None,
        note: str | None = None,
    ) -> StoredPoint:
        """Store the pose of a frame received after this call and latched after it
        (``next_point(timeout_s, not_before)``, the pipeline's): never one from before, when
        the arm may still have been moving."""
        asked_at = self._clock()
        if not streaming:
            raise NoLivePointError(
                "the arm is not connected and streaming: there is no current pose to capture"
            )
        point = next_point(LIVE_WITHIN_S, asked_at)
        if point is None:
            raise NoLivePointError(
                f"no frame from the arm within {LIVE_WITHIN_S} s of the request: the link is "
                "stale (is the arm still connected?)"
            )
        return self.capture(session_id, point, reference_mm=reference_mm, note=note)

    def stats(self) -> CaptureStats:
        with self._lock:
            return CaptureStats(
                trigger_points=self._trigger_points,
                triggers_without_session=self._without_session,
                trigger_failures=self._failures,
                manual_points=self._manual_points,
            )
