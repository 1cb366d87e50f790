"""The link to one arm: the reader thread, the port, and the read loop around the protocol core.

DISCONNECTED -> CONNECTING (open the port) -> HANDSHAKE (STOP_STREAM, IDENTIFY, clock burst,
START_STREAM: SPEC section 16) -> STREAMING, or IDLE while a fault keeps the arm from
streaming (until an I/O error, a stale line or stop()) -> BACKOFF -> CONNECTING ...
All protocol decisions are `HostProtocol`'s (protocol.py); this module reads, hands the bytes
and the time to it, and carries out the effects it returns.
A device with another protocol major version is refused: INCOMPATIBLE, never streamed from,
and identified again (IDENTIFY only, SPEC section 15) every ``Reconnect.incompatible_s``, so a
compatible arm plugged in in its place is taken within about a second. Every error is logged,
counted, kept as ``last_error`` and passed to ``on_error``; nothing raised on the reader thread
ends the thread.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence

from aacmm_daemon.driver.compensation import CompensationModel
from aacmm_daemon.driver.effects import (
    ButtonReady,
    Contact,
    Effect,
    LinkFailed,
    PointsReady,
    StateChanged,
    TriggerReady,
    Trouble,
    Write,
)
from aacmm_daemon.driver.errorlog import ErrorLog, LinkErrorRecord
from aacmm_daemon.driver.errors import IncompatibleDeviceError, LinkError
from aacmm_daemon.driver.events import BootKey, EventLedger, KnownBoot
from aacmm_daemon.driver.pipeline import PointPipeline
from aacmm_daemon.driver.protocol import HostProtocol
from aacmm_daemon.driver.statistics import (
    Counters,
    DecoderTotals,
    FrameRateMeter,
    LinkState,
    LinkStats,
)
from aacmm_daemon.driver.timing import LinkTiming, Reconnect
from aacmm_daemon.driver.transport import DEFAULT_BAUDRATE, Transport
from firmware_protocol import PAYLOAD_LENGTH, PROTOCOL_MAJOR, IdentifyReply, MessageType
from firmware_protocol.messages import FRAME_OVERHEAD

log = logging.getLogger(__name__)

CLOCK_FRAME_BYTES = PAYLOAD_LENGTH[MessageType.CLOCK] + FRAME_OVERHEAD
DEFAULT_TIMING = LinkTiming()
DEFAULT_RECONNECT = Reconnect()


class ArmLink:
    """Owns the reader thread; all port I/O happens on it."""

    def __init__(
        self,
        url: str,
        pipeline: PointPipeline,
        *,
        model: CompensationModel | None = None,
        baudrate: int = DEFAULT_BAUDRATE,
        timing: LinkTiming = DEFAULT_TIMING,
        reconnect: Reconnect = DEFAULT_RECONNECT,
        delivered_events: Mapping[BootKey, KnownBoot] | None = None,
        on_error: Callable[[LinkError | Exception], object] | None = None,
        on_state: Callable[[LinkState], object] | None = None,
        on_contact: Callable[[int, int, str], object] | None = None,
    ) -> None:
        """``model`` is the one holder of the active parameter set (shared with the parameter
        service; nominal if not given). ``timing`` holds the connection's numbers (stream
        rate, stale and command timeouts, pacing). ``delivered_events`` is the durable record
        of the boots met before, {(serial, boot_id): highest delivered id, or (T0 ticks,
        highest delivered id or None)}. ``on_contact(boot_id, t0_ticks, serial)`` is called on
        the reader thread at first contact with a boot, before any of its events is judged
        owned; it should make the record durable (SPEC section 11.2) and return."""
        self.url = url
        self.pipeline = pipeline
        self.model = CompensationModel() if model is None else model
        self.timing = timing
        self.reconnect = reconnect
        self.on_state = on_state
        self.on_contact = on_contact
        self.transport = Transport(url, baudrate)
        self.ledger = EventLedger(delivered_events)
        self._errors = ErrorLog(url, on_error)
        self._counters = Counters()
        self._decoded = DecoderTotals()
        self._meter = FrameRateMeter()
        self._transitions: Counter[str] = Counter()
        self._state = LinkState.DISCONNECTED
        self._protocol: HostProtocol | None = None
        self._identity: IdentifyReply | None = None
        self._handshakes = 0
        self._streamed = False
        self._stale_s = timing.stale_timeout_s
        self._incompatible = False
        self._retries = 0
        self._totals_lock = threading.Lock()
        self._stop = threading.Event()
        self._connected = threading.Event()
        self._thread: threading.Thread | None = None

    # -- public ------------------------------------------------------------------------------
    @property
    def state(self) -> LinkState:
        return self._state

    @property
    def identity(self) -> IdentifyReply | None:
        """The IDENTIFY_REPLY of the current (or, while disconnected, the last) device."""
        return self._identity

    def encoder_steps_deg(self) -> tuple[float, ...] | None:
        """The current (or last) device's encoder step per joint, degrees."""
        identity = self._identity
        return None if identity is None else tuple(360.0 / c for c in identity.counts_per_rev)

    @property
    def errors(self) -> Sequence[LinkErrorRecord]:
        """The last 100 errors, oldest first."""
        return self._errors.records

    @property
    def last_error(self) -> str | None:
        return self._errors.last

    @property
    def protocol(self) -> HostProtocol | None:
        """The protocol core of the current connection, if any."""
        return self._protocol

    @property
    def reader_thread(self) -> threading.Thread | None:
        return self._thread

    def start(self) -> None:
        if self._thread is not None:
            raise RuntimeError("this ArmLink was already started; make a new one")
        self._thread = threading.Thread(target=self._run, name="aacmm-link", daemon=True)
        self._thread.start()

    def stop(self, timeout: float = 5.0) -> None:
        """STOP_STREAM, close the port and end the reader thread."""
        self._stop.set()
        self.transport.cancel_read()
        if self._thread is not None:
            self._thread.join(timeout)
            if self._thread.is_alive():
                log.error("the arm reader thread did not stop within %.1f s", timeout)

    def wait_connected(self, timeout: float | None = None) -> bool:
        """True once streaming (within ``timeout`` seconds)."""
        return self._connected.wait(timeout)

    def sync(self, timeout: float = 30.0) -> bool:
        """A PING round trip behind every command in flight or due: True once it is
        acknowledged, so everything the arm sent before (replays included) has been handled.
        False if the link is not streaming or the answer does not come within ``timeout``."""
        protocol = self._protocol
        if protocol is None or self._state not in (LinkState.STREAMING, LinkState.IDLE):
            return False
        done = threading.Event()
        protocol.barriers.append(done.set)
        return done.wait(timeout)

    def stats(self) -> LinkStats:
        identity, pipeline = self._identity, self.pipeline
        with self._totals_lock:  # a connection's counters move to the totals as it closes
            protocol = self._protocol
            decoded = self._decoded.plus(
                None if protocol is None else protocol.stream.decoder.stats
            )
            retries = self._retries + (0 if protocol is None else protocol.commands.retries)
        measurement = None if protocol is None else protocol.measurement
        sync = None if measurement is None else measurement.clock_sync
        synced = sync is not None and sync.ready
        now = time.monotonic()
        wall_offset = time.time() - now
        c = self._counters
        return LinkStats(
            state=self._state.value,
            connected=self._state is LinkState.STREAMING,
            firmware=None if identity is None else ".".join(map(str, identity.firmware)),
            protocol_version=None
            if identity is None
            else f"{identity.protocol_major}.{identity.protocol_minor}",
            serial=None if identity is None else identity.serial,
            boot_id=None if identity is None else identity.boot_id,
            frames_received=decoded.frames,
            bytes_received=decoded.bytes_received,
            crc_errors=decoded.crc_errors,
            length_errors=decoded.length_errors,
            bytes_discarded=decoded.bytes_discarded,
            unknown_types=decoded.unknown_types,
            sequence_gaps=decoded.sequence_gaps,
            reconnects=max(0, self._handshakes - 1),
            frame_rate_hz=self._meter.rate_hz,
            encoder_error_frames=c.encoder_error_frames,
            points_computed=c.points_computed,
            triggers_delivered=pipeline.triggers_delivered,
            triggers_lost=self.ledger.lost,
            triggers_rejected=c.triggers_rejected,
            duplicate_events=self.ledger.duplicates,
            pending_triggers=pipeline.pending_triggers,
            sink_failures=pipeline.sink_failures,
            subscriber_drops=pipeline.subscriber_drops,
            device_overruns=c.device_overruns,
            last_error=self.last_error,
            errors=self._errors.count,
            clock_offset_us=sync.offset_us(now, wall_offset) if synced else None,
            clock_drift_ppm=sync.drift_ppm if synced else None,
            clock_rtt_us=sync.min_rtt_s * 1e6 if synced else None,
            device_error_code=0 if protocol is None else protocol.stream.fault,
            stale_timeout_s=self._stale_s,
            command_retries=retries,
            state_transitions=dict(self._transitions),
        )

    # -- state machine -----------------------------------------------------------------------
    def _set_state(self, state: LinkState) -> None:
        old = self._state
        if state is old:
            return
        self._state = state
        self._transitions[f"{old.value}->{state.value}"] += 1
        if state is LinkState.STREAMING:
            self._connected.set()
        else:
            self._connected.clear()
        log.info("arm link %s: %s -> %s", self.url, old.value, state.value)
        if self.on_state is not None:
            try:
                self.on_state(state)
            except Exception:
                log.exception("the link state callback failed")

    def _contact(self, contact: Contact) -> None:
        if self.on_contact is None:
            return
        try:
            self.on_contact(contact.boot_id, contact.t0_ticks, contact.serial)
        except Exception as exc:
            # Owned in this run all the same; only a restart before any trigger is stored
            # would then miss the triggers fired while the daemon was down.
            self._errors.record(
                LinkError(
                    f"could not record first contact with arm {contact.serial} "
                    f"(boot {contact.boot_id:08x}): {exc}"
                ),
                logging.ERROR,
            )

    def _run(self) -> None:
        backoff = self.reconnect.initial_s
        while not self._stop.is_set():
            self._set_state(LinkState.CONNECTING)
            incompatible = False
            try:
                self._connect()
            except IncompatibleDeviceError as exc:
                incompatible = True
                self._set_state(LinkState.INCOMPATIBLE)
                self._errors.record(exc, logging.ERROR)
            except LinkError as exc:
                self._errors.record(exc, logging.WARNING)
            except Exception as exc:
                self._errors.record(exc, logging.CRITICAL)
            streamed = self._disconnect()
            if self._stop.is_set():
                break
            if streamed:
                backoff = self.reconnect.initial_s
            if incompatible:
                delay = self.reconnect.incompatible_s
            else:
                self._set_state(LinkState.BACKOFF)
                delay, backoff = backoff, min(2 * backoff, self.reconnect.max_s)
            self._stop.wait(delay)
        self._set_state(LinkState.DISCONNECTED)

    def _connect(self) -> None:
        """One connection, from open until it fails (an exception) or stop() is called."""
        self.transport.open()
        timing = dataclasses.replace(
            self.timing, upstream_s=self.transport.transfer_s(CLOCK_FRAME_BYTES)
        )
        protocol = HostProtocol(self.model, self.ledger, self._counters, timing, self.url)
        self._protocol = protocol
        self._meter.reset()
        self._apply(protocol.start(time.monotonic(), stop_first=not self._incompatible))
        while not self._stop.is_set():
            # Wait for a byte or the protocol's next deadline, whichever is first: a byte wakes
            # the loop even while reads are held for pacing, so a probe event in it is decoded
            # at once and a clock reply is timed by the read that brought it.
            data = self.transport.receive(protocol.deadline - time.monotonic())
            now = time.monotonic()
            if data:
                self._apply(protocol.data_received(data, now, time.time() - now))
            else:
                self._apply(protocol.timer(now))
            self.pipeline.service()
            if self._meter.due(now):
                self._meter.update(now, self._counters.samples_received)

    def _apply(self, effects: list[Effect]) -> None:
        """Carry out what the protocol asks, in order (a LinkFailed ends the connection)."""
        pipeline = self.pipeline
        for effect in effects:
            kind = type(effect)
            if kind is PointsReady:
                pipeline.publish_points(effect.batch)
            elif kind is Write:
                self.transport.write(effect.data)
            elif kind is TriggerReady:
                pipeline.publish_trigger(effect.event)
            elif kind is ButtonReady:
                pipeline.publish_button(effect.change)
            elif kind is StateChanged:
                self._entered(effect.state)
            elif kind is Contact:
                self._contact(effect)
            elif kind is Trouble:
                self._errors.record(effect.error, effect.level)
            elif kind is LinkFailed:
                raise effect.error

    def _entered(self, state: LinkState) -> None:
        protocol = self._protocol
        if protocol is not None and protocol.identity is not None:
            self._identity = protocol.identity
            self._incompatible = protocol.identity.protocol_major != PROTOCOL_MAJOR
        if state in (LinkState.STREAMING, LinkState.IDLE) and self._state is LinkState.HANDSHAKE:
            self._handshakes += 1
            self._streamed = True
            self._use_stale_timeout(protocol.stale_s)
        self._set_state(state)

    def _use_stale_timeout(self, stale_s: float) -> None:
        """Log once (per value) that the configured timeout is below the protocol's limit."""
        if stale_s != self.timing.stale_timeout_s and stale_s != self._stale_s:
            log.warning(
                "stale timeout %.3f s is below the protocol's limit at this rate; using %.3f s",
                self.timing.stale_timeout_s,
                stale_s,
            )
        self._stale_s = stale_s

    def _disconnect(self) -> bool:
        """Close whatever is open; returns whether that connection got as far as streaming."""
        streamed, self._streamed = self._streamed, False
        protocol = self._protocol
        if protocol is not None:
            if protocol.identity is not None:
                self._identity = protocol.identity
                self._incompatible = protocol.identity.protocol_major != PROTOCOL_MAJOR
            stopping = self._stop.is_set() and self.transport.is_open
            try:  # written, not waited for: the port closes now
                self._apply(protocol.close(stop_stream=stopping))
            except LinkError as exc:
                log.warning("could not stop the arm's stream: %s", exc)
            with self._totals_lock:
                self._decoded.add(protocol.stream.decoder.stats)
                self._retries += protocol.commands.retries
                self._protocol = None
        self._meter.reset()
        self.transport.close()
        return streamed
