"""Liveness."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from aacmm_daemon.api.models.common import Response


class Health(Response):
    status: Literal["ok", "degraded"] = Field(
        description="'degraded' when the store cannot take writes (see `store`)"
    )
    store: Literal["ok", "full", "closed"] = Field(
        description="'full': the last write found the disk full (writes answer 507 until one "
        "succeeds); 'closed': the daemon is stopping"
    )
    version: str
    connected: bool = Field(description="whether the arm's link is up (the API is up anyway)")
    reader_alive: bool = Field(description="whether the serial reader thread is running")
    uptime_s: float
