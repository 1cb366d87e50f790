"""Device clock to host clock, from GET_CLOCK round trips (after Klipper's clocksync.py).

Each round trip gives one pair: the host instants of send and receive, and the device clock
read somewhere between them. That is all a host can know for sure: the device read its clock
after the command left and before the answer arrived, however the delay splits between the
two ways. So each pair bounds the line that maps ticks to host time from both sides, and the
fit is the line that keeps farthest inside every bound. Its slope is the centre of the slopes
whose band (tightest upper bound minus tightest lower bound, less a small prior cost of
leaving the nominal frequency) is within ``LEVEL`` of the widest; its offset is the middle of
that band. Unlike a regression on midpoints or send times (Klipper's), this cannot be pulled
by slow exchanges, which bound nothing tightly, and it follows the drift as soon as pairs
some time apart are tight, even when the only fast ones came in the connection's first burst
(an idle device answers faster than a streaming one). Pairs beyond ``WINDOW`` are dropped,
so crystal wander is followed.

Where in the band the line lies depends on the device. A 1.0 device may read its clock at any
instant of the round trip, so the line runs through the middle of the band. A 1.1 device
reads it less than 100 µs before the CLOCK frame goes on the wire (SPEC section 13), so all
of its answer latency (up to 20 ms) lies before the read: the line runs ``upstream_s`` below
the band's upper edge, the time the CLOCK frame takes to reach the host.

A 32-bit ``time`` is unwrapped against the line's estimate of the device clock when the frame
arrived (it was latched before that), not against the last CLOCK reply: correct at any legal
``clock_hz`` however slow the stream (SPEC section 13, protocol 1.1).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable

import numpy as np

WINDOW = 64
"""Round trips kept: about a minute at the steady rate of one per second."""

SLOPE_RANGE = 0.05
"""Slopes searched: the nominal frequency ±5 %, wider than any crystal or trimmed RC clock."""

LEVEL = 0.05
"""Slopes whose band is within this fraction of the widest count as equally good: their centre
is taken, not the edge of a near-flat top."""

PRIOR_SPAN_S = 0.05
"""A slope off nominal by a fraction δ costs the band δ times this: until the pairs span
more than about this long, the slope stays near the nominal frequency."""

_GRID = 33
_UNIT = np.linspace(0.0, 1.0, _GRID)
_ROUNDS = 7
"""Slopes are searched on a grid narrowed seven times by 32: to 1e-12 of the nominal."""
_U32 = 1 << 32
_QUARTER = 1 << 30


class ClockSync:
    """The tick-to-host line of one connection, fitted to its recent round trips."""

    def __init__(
        self, clock_hz: int, window: int = WINDOW, *, upstream_s: float | None = None
    ) -> None:
        """``upstream_s``: for a device that reads its clock just before sending CLOCK
        (protocol 1.1), how long the frame takes to reach the host; None for a 1.0 device."""
        if clock_hz <= 0:
            raise ValueError(f"device clock frequency must be positive, got {clock_hz}")
        if upstream_s is not None and upstream_s < 0:
            raise ValueError(f"the upstream delay cannot be negative, got {upstream_s}")
        self.clock_hz = clock_hz
        self.upstream_s = upstream_s
        self.margin_ticks = min(clock_hz // 4, _QUARTER)
        """How far past the estimated device clock a received frame's time may lie."""
        self._pairs: deque[tuple[float, int, float]] = deque(maxlen=window)
        self._last_clock: int | None = None
        self._x0 = 0.0
        self._y0 = 0
        self._seconds_per_tick = 1.0 / clock_hz
        self._offset = 0.0
        """Host seconds after ``_x0`` at which the device clock read ``_y0``."""
        self.samples = 0
        self.min_rtt_s = math.inf

    @property
    def ready(self) -> bool:
        return self.samples > 0

    @property
    def frequency_hz(self) -> float:
        return 1.0 / self._seconds_per_tick

    @property
    def drift_ppm(self) -> float:
        """How fast the device clock runs against the host's, in parts per million."""
        return (self.frequency_hz / self.clock_hz - 1.0) * 1e6

    @property
    def last_clock(self) -> int | None:
        return self._last_clock

    def add(self, sent: float, received: float, clock: int) -> None:
        """One round trip: host monotonic send and receive instants, device clock read between."""
        rtt = received - sent
        if rtt < 0:
            raise ValueError(f"round trip ends before it starts ({sent} > {received})")
        if self._last_clock is None or clock > self._last_clock:
            self._last_clock = clock
        if not self._pairs:
            self._x0, self._y0 = sent, clock
        self._pairs.append((sent - self._x0, clock - self._y0, rtt))
        self.samples += 1
        self._fit()

    def _fit(self) -> None:
        sent, ticks, rtt = (
            np.array(column, dtype=float) for column in zip(*self._pairs, strict=True)
        )
        received = sent + rtt
        self.min_rtt_s = float(rtt.min())

        nominal = 1.0 / self.clock_hz

        def bands(u: np.ndarray) -> np.ndarray:
            """The band at each slope ``u`` (host s per tick), less the prior's cost."""
            drop = np.multiply.outer(u, ticks)
            width = (received - drop).min(axis=1) - (sent - drop).max(axis=1)
            return width - PRIOR_SPAN_S * np.abs(u / nominal - 1.0)

        low, high = nominal * (1 - SLOPE_RANGE), nominal * (1 + SLOPE_RANGE)
        best = _peak(bands, low, high)
        widest = float(bands(np.array([best]))[0])
        level = widest - LEVEL * abs(widest)
        u = 0.5 * (_edge(bands, level, best, low) + _edge(bands, level, best, high))
        drop = u * ticks
        self._seconds_per_tick = u
        upper, lower = float((received - drop).min()), float((sent - drop).max())
        if self.upstream_s is None:
            self._offset = 0.5 * (upper + lower)
        else:
            self._offset = max(lower, upper - self.upstream_s)

    def widen(self, time32: np.ndarray, host_now: float) -> np.ndarray:
        """32-bit times of frames received at host monotonic ``host_now`` to full ticks.

        Each is the latest tick with those low bits that is not after the estimated device
        clock at ``host_now`` plus `margin_ticks` (the frame was latched before it arrived).
        Right for any frame latched less than 2^32 − `margin_ticks` ticks before it arrived.
        """
        upper = self._upper(host_now)
        ticks = np.uint32(upper & (_U32 - 1)) - np.asarray(time32, dtype=np.uint32)
        return upper - ticks.astype(np.int64)

    def widen_event(self, time32: int, host_now: float) -> int:
        """`widen` for one time (an event, perhaps replayed from long ago)."""
        upper = self._upper(host_now)
        return upper - ((upper - time32) & (_U32 - 1))

    def _upper(self, host_now: float) -> int:
        if self._last_clock is None:
            raise RuntimeError("no CLOCK reply yet: the 32-bit times cannot be widened")
        now = max(self._last_clock, math.ceil(self.device_ticks(host_now)))
        return now + self.margin_ticks

    def host_time(self, ticks: np.ndarray, offset_s: float = 0.0) -> np.ndarray:
        """Host seconds (monotonic + ``offset_s``) at which the device clock read ``ticks``."""
        host = (ticks - self._y0) * self._seconds_per_tick
        host += self._x0 + self._offset + offset_s
        return host

    def host_time_one(self, ticks: int) -> float:
        return self._x0 + self._offset + (ticks - self._y0) * self._seconds_per_tick

    def device_ticks(self, host_monotonic: float) -> float:
        """The inverse mapping: the device clock expected at a host instant."""
        return self._y0 + (host_monotonic - self._x0 - self._offset) / self._seconds_per_tick

    def offset_us(self, host_monotonic: float, wall_offset_s: float) -> float:
        """Host time minus device time (both in µs) at a host instant: the clock offset.

        ``wall_offset_s`` turns monotonic into unix time, so the offset is unix µs minus device
        µs since boot; it moves by ``drift_ppm`` µs per second.
        """
        device_us = self.device_ticks(host_monotonic) * 1e6 / self.clock_hz
        return (host_monotonic + wall_offset_s) * 1e6 - device_us


def _peak(f: Callable[[np.ndarray], np.ndarray], low: float, high: float) -> float:
    """Where concave ``f`` is highest on [low, high]: a grid, narrowed round the best point."""
    for _ in range(_ROUNDS):
        u = low + (high - low) * _UNIT
        i = int(np.argmax(f(u)))
        low, high = u[max(i - 1, 0)], u[min(i + 1, _GRID - 1)]
    return 0.5 * (low + high)


def _edge(f: Callable[[np.ndarray], np.ndarray], level: float, inside: float, end: float) -> float:
    """Where concave ``f``, at least ``level`` at ``inside``, falls below it towards ``end``
    (``end`` itself if it never does)."""
    if f(np.array([end]))[0] >= level:
        return end
    for _ in range(_ROUNDS):
        u = inside + (end - inside) * _UNIT
        j = int(np.argmax(f(u) < level))  # the first point below: concave, so all after it are
        inside, end = u[j - 1], u[j]
    return inside
