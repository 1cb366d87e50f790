"""Probe and button events of one connection, as the host protocol core receives them.

Each event is placed in time (a frame that arrives before the first CLOCK reply waits for
it), judged by the ledger (owned, not owned, duplicate, SPEC section 11.2), re-requested when
ids are missing (section 11.3), and compensated with the points latched at its instant.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from aacmm_daemon.driver.compensation import encoder_error_joints
from aacmm_daemon.driver.effects import ButtonReady, Contact, TriggerReady
from aacmm_daemon.driver.points import ButtonChange, TriggerEvent
from firmware_protocol import ButtonEvent, Flag, Frame, ProbeEvent

if TYPE_CHECKING:
    from aacmm_daemon.driver.protocol import HostProtocol

log = logging.getLogger(__name__)


class EventIntake:
    """What arrives of events; holds the frames that came before they could be placed."""

    def __init__(self, protocol: HostProtocol) -> None:
        self.protocol = protocol
        self.contact_pending = True
        """No CLOCK reply yet on this connection: events cannot be placed in time."""
        self._early: list[Frame] = []

    def contact(self, ticks: int) -> None:
        """The first CLOCK of this connection read ``ticks``: T0 for a new boot, and the
        early frames can be placed now."""
        protocol = self.protocol
        self.contact_pending = False
        serial, boot_id = protocol.boot
        if protocol.ledger.contact(protocol.boot, ticks):
            # Durable before any event is judged owned: a restart must find this same T0.
            protocol.emit(Contact(serial, boot_id, ticks))
        early, self._early = self._early, []
        now = protocol.now
        for frame in early:
            protocol.dispatch(frame, now)

    def probe(self, frame: Frame, received_at: float) -> None:
        event: ProbeEvent = frame.message
        protocol = self.protocol
        measurement = protocol.measurement
        if measurement is None or not measurement.dated:
            self._early.append(frame)  # placed in time, hence owned or not, after the CLOCK
            return
        ledger, recovery, boot = protocol.ledger, protocol.recovery, protocol.boot
        replayed = bool(event.flags & Flag.REPLAY)
        if replayed and recovery.outstanding is not None:
            protocol.commands.touch(received_at)  # SPEC section 9 rule 7
            recovery.replayed(event.event_id, received_at)
        device_us, ticks, host = measurement.times(event.time, received_at, protocol.wall_offset_s)
        deliver, wanted = ledger.accept(boot, event.event_id, ticks)
        # While a RESEND_EVENTS is out, its answer asks for whatever is still wanted.
        if wanted and recovery.outstanding is None and (request := ledger.wanted(boot)):
            log.warning(
                "probe trigger %d: re-requesting the ids from %d", event.event_id, request[0]
            )
            recovery.ask(*request, received_at)
        if not deliver:
            return
        refusal = protocol.model.temperatures.trigger_refusal()
        if refusal is not None:
            protocol.counters.triggers_rejected += 1
            log.error("probe trigger %d discarded: %s", event.event_id, refusal)
            return
        point = measurement.point(frame.seq, device_us, host, event.counts, event.flags)
        if point is None:
            counters = protocol.counters
            counters.encoder_error_frames += 1
            counters.triggers_rejected += 1
            log.error(
                "probe trigger %d discarded: encoder error on joint(s) %s at the trigger instant",
                event.event_id,
                encoder_error_joints(event.flags),
            )
            return
        serial, boot_id = boot
        trigger = TriggerEvent(event.event_id, boot_id, point, replayed, serial=serial)
        protocol.emit(TriggerReady(trigger))

    def button(self, frame: Frame, received_at: float) -> None:
        event: ButtonEvent = frame.message
        protocol = self.protocol
        measurement = protocol.measurement
        if measurement is None or not measurement.dated:
            self._early.append(frame)
            return
        device_us, _, host = measurement.times(event.time, received_at, protocol.wall_offset_s)
        change = ButtonChange(device_us, host, event.buttons, event.changed)
        protocol.emit(ButtonReady(change))
