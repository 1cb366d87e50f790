"""When a streaming arm's samples are due: exact device instants, counted from the stream's start.

Sample n of a stream started at device time T0 at R Hz is due at T0 + n * clock_hz // R ticks,
so the rate is exact over any length of stream and however late the caller asks. Samples the
caller has no room for are skipped, never sent late; the caller counts them as overruns.
"""

from __future__ import annotations

import numpy as np

_NONE = np.empty(0, dtype=np.int64)
_NONE.setflags(write=False)


class SampleSchedule:
    """The sample instants of one stream (``rate_hz`` 0: not streaming)."""

    def __init__(self, clock_hz: int) -> None:
        self.clock_hz = clock_hz
        self.rate_hz = 0
        self._start_ticks = 0
        self._next_index = 0

    def start(self, rate_hz: int, start_ticks: int) -> None:
        """A new schedule from device time ``start_ticks``: its first sample is due then."""
        self.rate_hz = rate_hz
        self._start_ticks = start_ticks
        self._next_index = 0

    def stop(self) -> None:
        self.rate_hz = 0

    def next_ticks(self) -> int:
        """Device time of the next sample due (while streaming)."""
        return self._start_ticks + self._next_index * self.clock_hz // self.rate_hz

    def due(self, ticks_now: int, room: int | None) -> tuple[np.ndarray, int]:
        """Device times of the samples passed since the last call, at most ``room`` of them
        (the newest: the oldest are the ones skipped), and how many were skipped."""
        hz, rate = self.clock_hz, self.rate_hz
        if not rate:
            return _NONE, 0
        last_due = ((ticks_now - self._start_ticks + 1) * rate - 1) // hz
        due = last_due + 1 - self._next_index
        if due <= 0:
            return _NONE, 0
        fit = due if room is None else max(0, min(due, room))
        skipped = due - fit
        index = np.arange(self._next_index + skipped, last_due + 1, dtype=np.int64)
        self._next_index = last_due + 1
        return self._start_ticks + index * hz // rate, skipped
