"""Putting points into sessions: every probe trigger, and on-demand captures of the live pose.

`record_trigger` is the pipeline's trigger sink. It runs on the reader thread and returns only
after the point is committed to the newest open session, so a trigger a client has seen on the
stream is already on disk. Which point a trigger became is remembered for a while, so the
stream can tell clients the stored point's id.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from aacmm_daemon.services.errors import NoLivePointError
from aacmm_daemon.store import ConflictError, PointRecord, Store, StoredPoint, StoreError

if TYPE_CHECKING:
    from aacmm_daemon.driver import Point, TriggerEvent

log = logging.getLogger(__name__)

RECENT_EVENTS = 1024


@dataclass(frozen=True)
class CaptureStats:
    trigger_points: int
    triggers_without_session: int
    trigger_failures: int
    manual_points: int


@dataclass(frozen=True)
class StoredTrigger:
    """Where a probe trigger went: its session and point id, or None when no session was open."""

    session_id: int | None
    point_id: int | None


def point_record(
    point: Point,
    source: str,
    *,
    event_id: int | None = None,
    boot_id: int | None = None,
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
        self._recent: OrderedDict[tuple[int, int], StoredTrigger] = OrderedDict()
        self._trigger_points = 0
        self._without_session = 0
        self._failures = 0
        self._manual_points = 0
        self.temperatures: Callable[[], Sequence[float | None] | None] = lambda: None
        """The arm's latest temperatures, stamped on every stored point (the daemon sets it)."""

    def record_trigger(self, event: TriggerEvent) -> None:
        """Trigger sink: store the event's point in the open session before it is announced.

        A store failure propagates: the pipeline then holds the trigger and offers it again,
        so no trigger is lost while the disk is full or busy. A session closed in the same
        instant is not a failure: the trigger simply goes unstored.
        """
        stored = StoredTrigger(None, None)
        try:
            session = self._store.open_session()
            if session is not None:
                record = point_record(
                    event.point,
                    "trigger",
                    event_id=event.event_id,
                    boot_id=event.boot_id,
                    temperatures_c=self.temperatures(),
                )
                try:
                    point = self._store.add_point(session.id, record)
                    stored = StoredTrigger(session.id, point.id)
                except ConflictError as exc:
                    log.warning("probe trigger %d not stored: %s", event.event_id, exc)
            if stored.point_id is None:
                self._store.record_delivery(event.boot_id, event.event_id)
        except StoreError:
            with self._lock:
                self._failures += 1
            raise
        with self._lock:
            if stored.point_id is None:
                self._without_session += 1
            else:
                self._trigger_points += 1
            self._recent[(event.boot_id, event.event_id)] = stored
            while len(self._recent) > RECENT_EVENTS:
                self._recent.popitem(last=False)

    def stored_trigger(self, boot_id: int, event_id: int) -> StoredTrigger | None:
        """Where a recent trigger was stored (None if it is too old to be remembered)."""
        with self._lock:
            return self._recent.get((boot_id, event_id))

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

    def stats(self) -> CaptureStats:
        with self._lock:
            return CaptureStats(
                trigger_points=self._trigger_points,
                triggers_without_session=self._without_session,
                trigger_failures=self._failures,
                manual_points=self._manual_points,
            )
