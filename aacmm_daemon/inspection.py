"""What inspection software connects to, built from the settings: the I++ DME server and the
generic point outputs, both fed by one `PointFeed` over the pipeline.

The composition root makes one `InspectionLinks` and starts it on the event loop once the
HTTP API listens; closing it ends every I++ connection and output.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from aacmm_daemon.ippdme.arm import ArmMachine
from aacmm_daemon.ippdme.server import IppDmeServer
from aacmm_daemon.point_feed import PointFeed
from aacmm_daemon.point_outputs import PointOutput, parse_target

if TYPE_CHECKING:
    from aacmm_daemon.api.context import AppContext
    from aacmm_daemon.settings import Settings

log = logging.getLogger(__name__)


class InspectionLinks:
    def __init__(self, settings: Settings, context: AppContext) -> None:
        self.feed = PointFeed(context.pipeline)
        self.ippdme: IppDmeServer | None = None
        if settings.ippdme_port is not None:
            machine = ArmMachine(
                context.probes,
                context.pipeline,
                lambda: context.parameters.active()[0],
                stale_s=max(1.0, 4 * settings.stale_timeout_s),
            )
            self.ippdme = IppDmeServer(
                machine,
                host=settings.ippdme_host,
                port=settings.ippdme_port,
                allow=settings.ippdme_allow,
            )
        self.outputs = [PointOutput(parse_target(text)) for text in settings.point_outputs]

    @property
    def active(self) -> bool:
        return self.ippdme is not None or bool(self.outputs)

    async def start(self) -> None:
        """On the loop; OSError when the I++ port cannot be bound."""
        if not self.active:
            return
        if self.ippdme is not None:
            await self.ippdme.start()
            self.feed.add(self.ippdme)
        for output in self.outputs:
            await output.start()
            self.feed.add(output)
        self.feed.start()

    async def close(self) -> None:
        self.feed.close()
        if self.ippdme is not None:
            await self.ippdme.close()
        for output in self.outputs:
            await output.close()
