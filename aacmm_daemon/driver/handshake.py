"""The connection procedure of SPEC section 16, as states of the host protocol core.

STOP_STREAM first (section 14, "Host change": a known state, the previous host's SAMPLEs and
overrun flag gone, and its ACK proves the link), IDENTIFY and the version check, a burst of
GET_CLOCKs (the first one is first contact with a new boot, section 11.2), START_STREAM. Each
step is taken when the previous one's answer is handled; nothing here waits or reads. A
command without an answer after all its attempts ends the connection with a HandshakeError.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from aacmm_daemon.driver.commands import PendingCommand
from aacmm_daemon.driver.compensation import CompensationError
from aacmm_daemon.driver.errors import HandshakeError, IncompatibleDeviceError
from aacmm_daemon.driver.timing import CLOCK_BURST, Phase
from firmware_protocol import (
    PROTOCOL_MAJOR,
    Identify,
    IdentifyReply,
    NakError,
    StartStream,
    StopStream,
)

if TYPE_CHECKING:
    from aacmm_daemon.driver.protocol import HostProtocol

log = logging.getLogger(__name__)


class Handshake:
    """One run of the connection procedure on a protocol object."""

    def __init__(self, protocol: HostProtocol, stop_first: bool) -> None:
        """``stop_first`` is False for a port whose device last spoke another major version:
        to it nothing but IDENTIFY is sent (section 15) until a reply shows this major; then
        STOP_STREAM follows and the procedure goes on as usual (1.1, section 16 step 1)."""
        self.protocol = protocol
        self.stop_first = stop_first
        self._identify_tries = 0
        self._burst = CLOCK_BURST

    def begin(self) -> None:
        if self.stop_first:
            self._stop()
        else:
            self._identify()

    def _answered(self, pending: PendingCommand) -> bool:
        """Whether the command got an answer; if not, the handshake has failed."""
        protocol = self.protocol
        if protocol.phase is Phase.ENDED:
            return False
        if pending.failed:
            protocol.fail(
                HandshakeError(
                    f"no valid answer to {pending.name} from {protocol.name} after "
                    f"{len(pending.sends)} attempts: is this an AACMM arm, powered, on the "
                    "right port and baud rate?"
                )
            )
        return not pending.failed

    def _stop(self) -> None:
        self.protocol.phase = Phase.STOPPING
        self.protocol.send(StopStream(), self._stopped)

    def _stopped(self, pending: PendingCommand) -> None:
        if self._answered(pending):
            self._identify() if self.stop_first else self._adopt()

    def _identify(self) -> None:
        self.protocol.phase = Phase.IDENTIFYING
        self._identify_tries += 1
        self.protocol.send(Identify(), self._identified)

    def _identified(self, pending: PendingCommand) -> None:
        """IDENTIFY until an ACK comes with its reply (the reply alone may be lost)."""
        protocol, name = self.protocol, self.protocol.name
        if not self._answered(pending):
            return
        if not pending.acked:
            protocol.fail(
                HandshakeError(f"the arm on {name} refused IDENTIFY: {pending.describe()}")
            )
            return
        if not isinstance(pending.reply, IdentifyReply):
            if self._identify_tries < protocol.commands.attempts:
                log.info("IDENTIFY was acknowledged without its reply; asking again")
                self._identify()
            else:
                protocol.fail(
                    HandshakeError(
                        f"the arm on {name} sent no IDENTIFY_REPLY in {self._identify_tries} tries"
                    )
                )
            return
        identity = protocol.identity = pending.reply
        if identity.protocol_major != PROTOCOL_MAJOR:
            protocol.fail(
                IncompatibleDeviceError(
                    f"the arm on {name} (serial {identity.serial}, firmware "
                    f"{'.'.join(map(str, identity.firmware))}) speaks protocol "
                    f"{identity.protocol_major}.{identity.protocol_minor}; this daemon speaks "
                    f"{PROTOCOL_MAJOR}.x. Update the daemon or the arm's firmware so they match."
                )
            )
        elif not self.stop_first:
            log.info("the arm on %s speaks protocol %d.x again", name, PROTOCOL_MAJOR)
            self._stop()
        else:
            self._adopt()

    def _adopt(self) -> None:
        protocol = self.protocol
        try:
            protocol.adopt()
        except (CompensationError, ValueError) as exc:
            protocol.fail(
                HandshakeError(f"the arm on {protocol.name} sent an unusable identity: {exc}")
            )
            return
        protocol.phase = Phase.SYNCING
        protocol.request_clock()

    def clock_answered(self, pending: PendingCommand, placed: bool) -> None:
        """A GET_CLOCK of the burst is done (``placed``: its CLOCK reply came)."""
        if not placed:
            if not self._answered(pending):
                return
            self.protocol.counters.clock_failures += 1
        self._burst -= 1
        if self._burst > 0:
            self.protocol.request_clock()
        else:
            self._start_stream()

    def _start_stream(self) -> None:
        protocol = self.protocol
        identity = protocol.identity
        assert identity is not None
        wanted = protocol.timing.rate_hz
        rate = min(wanted, identity.max_rate_hz)
        if rate < wanted:
            log.warning("the arm streams at most %d Hz; using that instead of %d Hz", rate, wanted)
        protocol.phase = Phase.STARTING

        def answered(pending: PendingCommand) -> None:
            if not self._answered(pending):
                return
            if pending.acked or pending.nak_error == NakError.NOT_ALLOWED:
                protocol.run(rate, pending.acked)
            else:
                protocol.fail(
                    HandshakeError(
                        f"the arm on {protocol.name} would not start streaming: "
                        f"{pending.describe()}"
                    )
                )

        protocol.send(StartStream(rate), answered)
