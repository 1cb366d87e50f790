"""The one way a test waits for something another thread or process makes happen.

It polls a condition (a round trip, a stored row, a received message) until it holds, and
fails naming what did not happen. It never sleeps instead of checking, so a slow machine only
makes a test slower, never wrong.
"""

from __future__ import annotations

import time
from collections.abc import Callable

POLL_S = 0.01


def wait_for(
    condition: Callable[[], object], timeout_s: float, what: str = "the condition"
) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(POLL_S)
