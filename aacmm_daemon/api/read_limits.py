"""A budget for reads, so that polling clients cannot take the event loop from the arm.

Probe-trigger delivery to the streams and the capture requests share the event loop with
every read. Clients that poll back to back (one request as soon as the last answer came) ask
for as much as the daemon can serve, and every trigger then waits its turn behind their
requests. So reads (GET and HEAD, other than /healthz, /metrics and the live streams) draw
from one token bucket (generic cell rate algorithm): within the budget they run at once; over
it they are delayed until their slot, which paces a polling client to the budget without
costing CPU; when the wait would exceed `max_wait_s` the read is refused with 429 and a
`Retry-After`. Writes are never limited: they are what the technician is doing.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import anyio
from starlette.types import ASGIApp, Receive, Scope, Send

from aacmm_daemon.api.problems import send_problem

EXEMPT_PATHS = frozenset({"/healthz", "/metrics", "/v1/points/events"})
READ_METHODS = frozenset({"GET", "HEAD"})


@dataclass(frozen=True)
class ReadLimit:
    """The settings: reads per second, how many at once, the longest delay before 429."""

    rate_hz: float
    burst: int
    max_wait_s: float


class ReadBudget:
    """Generic cell rate algorithm: `rate_hz` reads per second, `burst` of them at once."""

    def __init__(
        self, rate_hz: float, burst: int, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.interval = 1.0 / rate_hz
        self.tolerance = (burst - 1) * self.interval
        self._clock = clock
        self._tat = clock()  # theoretical arrival time of the next read
        self.delayed = 0
        self.refused = 0

    def reserve(self, max_wait_s: float) -> float | None:
        """Seconds to wait before running this read, or None to refuse it."""
        now = self._clock()
        tat = max(self._tat, now)
        wait = tat - self.tolerance - now
        if wait > max_wait_s:
            self.refused += 1
            return None
        self._tat = tat + self.interval
        if wait > 0:
            self.delayed += 1
            return wait
        return 0.0


class ReadLimiter:
    """Pure ASGI, inside the browser guard: paces reads to the budget."""

    def __init__(self, app: ASGIApp, budget: ReadBudget, max_wait_s: float) -> None:
        self.app = app
        self.budget = budget
        self.max_wait_s = max_wait_s

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if (
            scope["type"] == "http"
            and scope["method"] in READ_METHODS
            and scope["path"] not in EXEMPT_PATHS
        ):
            wait = self.budget.reserve(self.max_wait_s)
            if wait is None:
                retry = max(1, math.ceil(self.max_wait_s))
                await send_problem(
                    send,
                    429,
                    "too many reads: the daemon keeps the arm's triggers and captures ahead of "
                    f"polling; retry in {retry} s or poll less often (read_rate_limit_hz)",
                    kind="too-many-reads",
                    headers={"Retry-After": str(retry)},
                    instance=scope["path"],
                )
                return
            if wait > 0:
                await anyio.sleep(wait)
        await self.app(scope, receive, send)
