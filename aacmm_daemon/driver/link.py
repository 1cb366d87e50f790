"""The link to one arm: a reader thread running the connect / handshake / stream state machine.

DISCONNECTED -> CONNECTING (open the port) -> HANDSHAKE (STOP_STREAM, IDENTIFY, clock burst,
START_STREAM: SPEC section 16) -> STREAMING, or IDLE while a fault keeps the arm from
streaming (until an I/O error, a stale line or stop()) -> BACKOFF -> CONNECTING ...
A device with another protocol major version is refused: INCOMPATIBLE, never streamed from,
and identified again (IDENTIFY only, SPEC section 15) every ``incompatible_backoff_s``, so a
compatible arm plugged in in its place is taken within about a second. Every error is logged,
counted, kept as ``last_error`` and passed to ``on_error``; nothing raised on the reader thread
ends the thread.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence

from aacmm_daemon.driver.commands import COMMAND_ATTEMPTS, COMMAND_TIMEOUT_S
from aacmm_daemon.driver.errorlog import ErrorLog, LinkErrorRecord
from aacmm_daemon.driver.errors import (
    ArmFaultError,
    IncompatibleDeviceError,
    LinkError,
    StaleLinkError,
)
from aacmm_daemon.driver.events import EventLedger, KnownBoot
from aacmm_daemon.driver.handshake import Handshake
from aacmm_daemon.driver.pipeline import PointPipeline
from aacmm_daemon.driver.session import Session
from aacmm_daemon.driver.statistics import (
    Counters,
    DecoderTotals,
    FrameRateMeter,
    LinkState,
    LinkStats,
)
from aacmm_daemon.driver.transport import DEFAULT_BAUDRATE, Transport
from firmware_protocol import PROTOCOL_MAJOR, IdentifyReply, StopStream

log = logging.getLogger(__name__)

CLOCK_FRAME_BYTES = 15

DEFAULT_STALE_TIMEOUT_S = 0.5
"""The daemon's default (SPEC section 14); raised to the spec's lower limit at slow rates."""


def stale_limit(rate_hz: int) -> float:
    """SPEC section 14: the least stale timeout at a rate, min(max(10 / rate, 0.1 s), 2.5 s)."""
    return min(max(10.0 / rate_hz, 0.1), 2.5)


class ArmLink:
    """Owns the reader thread; all port I/O happens on it."""

    def __init__(
        self,
        url: str,
        pipeline: PointPipeline,
        *,
        baudrate: int = DEFAULT_BAUDRATE,
        stale_timeout_s: float = DEFAULT_STALE_TIMEOUT_S,
        rate_hz: int = 1000,
        command_timeout_s: float = COMMAND_TIMEOUT_S,
        command_attempts: int = COMMAND_ATTEMPTS,
        backoff_initial_s: float = 0.1,
        backoff_max_s: float = 2.0,
        incompatible_backoff_s: float = 1.0,
        read_timeout_s: float = 0.02,
        read_interval_s: float = 0.002,
        delivered_events: Mapping[int, KnownBoot] | None = None,
        on_error: Callable[[LinkError | Exception], object] | None = None,
        on_state: Callable[[LinkState], object] | None = None,
        on_contact: Callable[[int, int, str], object] | None = None,
    ) -> None:
        """``delivered_events`` is the durable record of the boots met before, {boot_id:
        highest delivered id} or {boot_id: (T0 ticks, highest delivered id or None)}.
        ``on_contact(boot_id, t0_ticks, serial)`` is called on the reader thread at first
        contact with a boot, before any of its events is judged owned; it should make the
        record durable (SPEC section 11.2) and return."""
        if not 1 <= rate_hz <= 0xFFFF:
            raise ValueError(f"stream rate must be 1..65535 Hz, got {rate_hz}")
        if stale_timeout_s <= 0:
            raise ValueError(f"stale timeout must be positive, got {stale_timeout_s}")
        if command_timeout_s <= 0 or command_attempts < 1:
            raise ValueError(
                f"commands need a positive timeout and at least one attempt, got "
                f"{command_timeout_s} s and {command_attempts}"
            )
        self.url = url
        self.pipeline = pipeline
        self.stale_timeout_s = stale_timeout_s
        self.rate_hz = rate_hz
        self.command_timeout_s = command_timeout_s
        self.command_attempts = command_attempts
        self.backoff_initial_s = backoff_initial_s
        self.backoff_max_s = backoff_max_s
        self.incompatible_backoff_s = incompatible_backoff_s
        self.read_interval_s = read_interval_s
        self.on_state = on_state
        self.on_contact = on_contact
        self.transport = Transport(url, baudrate, read_timeout_s)
        self.ledger = EventLedger(delivered_events)
        self._errors = ErrorLog(url, on_error)
        self._counters = Counters()
        self._decoded = DecoderTotals()
        self._meter = FrameRateMeter()
        self._transitions: Counter[str] = Counter()
        self._state = LinkState.DISCONNECTED
        self._session: Session | None = None
        self._identity: IdentifyReply | None = None
        self._handshakes = 0
        self._streamed = False
        self._stale_s = stale_timeout_s
        self._incompatible = False
        self._fault_reported = 0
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

    @property
    def errors(self) -> Sequence[LinkErrorRecord]:
        """The last 100 errors, oldest first."""
        return self._errors.records

    @property
    def last_error(self) -> str | None:
        return self._errors.last

    @property
    def session(self) -> Session | None:
        return self._session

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
        session = self._session
        if session is None or self._state not in (LinkState.STREAMING, LinkState.IDLE):
            return False
        done = threading.Event()
        session.barriers.append(done)
        return done.wait(timeout)

    def stats(self) -> LinkStats:
        identity, pipeline = self._identity, self.pipeline
        with self._totals_lock:  # a connection's counters move to the totals as it closes
            session = self._session
            decoded = self._decoded.plus(None if session is None else session.decoder.stats)
            retries = self._retries + (0 if session is None else session.commands.retries)
        sync = None if session is None else session.clock_sync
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
            device_error_code=0 if session is None else session.fault,
            stale_timeout_s=self._stale_s,
            command_retries=retries,
            state_transitions=dict(self._transitions),
        )

    # -- state machine -------------------------------------------------------------------------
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

    def _contact(self, boot_id: int, t0_ticks: int, serial: str) -> None:
        if self.on_contact is None:
            return
        try:
            self.on_contact(boot_id, t0_ticks, serial)
        except Exception as exc:
            # Owned in this run all the same; only a restart before any trigger is stored
            # would then miss the triggers fired while the daemon was down.
            self._errors.record(
                LinkError(
                    f"could not record first contact with arm {serial} (boot {boot_id:08x}): {exc}"
                ),
                logging.ERROR,
            )

    def _run(self) -> None:
        backoff = self.backoff_initial_s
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
                backoff = self.backoff_initial_s
            if incompatible:
                delay = self.incompatible_backoff_s
            else:
                self._set_state(LinkState.BACKOFF)
                delay, backoff = backoff, min(2 * backoff, self.backoff_max_s)
            self._stop.wait(delay)
        self._set_state(LinkState.DISCONNECTED)

    def _connect(self) -> None:
        """One connection, from open until it fails (an exception) or stop() is called."""
        self.transport.open()
        session = Session(
            self.transport.write,
            self.pipeline,
            self.ledger,
            self._counters,
            self.command_timeout_s,
            command_attempts=self.command_attempts,
            upstream_s=self.transport.transfer_s(CLOCK_FRAME_BYTES),
            on_contact=self._contact,
        )
        self._session = session
        self._set_state(LinkState.HANDSHAKE)
        handshake = Handshake(
            self.url, session, lambda: self._pump(session), self._stop, self.command_timeout_s
        )
        try:
            rate = handshake.run(self.rate_hz, stop_first=not self._incompatible)
        finally:
            if handshake.identity is not None:
                self._identity = handshake.identity
                self._incompatible = handshake.identity.protocol_major != PROTOCOL_MAJOR
        if rate is None or self._stop.is_set():
            return
        self._use_stale_timeout(max(self.stale_timeout_s, stale_limit(rate)))
        session.quiet_s = self._stale_s / 2
        self._handshakes += 1
        self._streamed = True
        self._meter.reset()
        self._stream(session)

    def _use_stale_timeout(self, stale_s: float) -> None:
        """Log once (per value) that the configured timeout is below the protocol's limit."""
        if stale_s != self.stale_timeout_s and stale_s != self._stale_s:
            log.warning(
                "stale timeout %.3f s is below the protocol's limit at this rate; using %.3f s",
                self.stale_timeout_s,
                stale_s,
            )
        self._stale_s = stale_s

    def _disconnect(self) -> bool:
        """Close whatever is open; returns whether that connection got as far as streaming."""
        streamed, self._streamed = self._streamed, False
        session = self._session
        if session is not None:
            session.commands.cancel_all()
            if self._stop.is_set() and self.transport.is_open and session.identity is not None:
                try:  # written, not waited for: the port closes now
                    session.commands.send(StopStream(), self.command_timeout_s, attempts=1)
                except LinkError as exc:
                    log.warning("could not stop the arm's stream: %s", exc)
            with self._totals_lock:
                self._decoded.add(session.decoder.stats)
                self._retries += session.commands.retries
                self._session = None
        self._meter.reset()
        self.transport.close()
        return streamed

    # -- streaming ---------------------------------------------------------------------------
    def _pump(self, session: Session) -> bool:
        data = self.transport.read()
        now = time.monotonic()
        if data:
            session.feed(data, now)
        else:
            session.expire_partial(now)
        return bool(data)

    def _stream(self, session: Session) -> None:
        """Read, process, service; between reads that found data, let a few frames gather.

        Pacing reads at ``read_interval_s`` halves the per-read overhead at 1 kHz for at most
        that much extra latency; it is skipped while a command (a clock query) is in flight,
        so that the answer is timestamped the moment it arrives.
        """
        pipeline, meter, stale = self.pipeline, self._meter, self._stale_s
        interval = self.read_interval_s
        next_read = 0.0
        while not self._stop.is_set():
            self._follow_device(session)
            if interval and not session.commands.outstanding:
                pause = next_read - time.monotonic()
                if pause > 0:
                    time.sleep(pause)
            if self._pump(session):
                next_read = time.monotonic() + interval
            now = time.monotonic()
            session.service(now)
            pipeline.service()
            if meter.due(now):
                meter.update(now, self._counters.samples_received)
            if session.failure is not None:
                raise StaleLinkError(
                    f"{session.failure} on {self.url}: treating the link as disconnected"
                )
            silent = now - session.last_frame_at
            if silent > stale:
                raise StaleLinkError(
                    f"no frame from the arm on {self.url} for {silent:.2f} s "
                    f"(limit {stale:.2f} s): treating the link as disconnected"
                )

    def _follow_device(self, session: Session) -> None:
        """STREAMING while the arm streams; IDLE (link alive, no points) while it does not."""
        self._set_state(LinkState.STREAMING if session.device_streaming else LinkState.IDLE)
        fault = session.fault
        if fault != self._fault_reported:
            self._fault_reported = fault
            if fault:
                self._errors.record(
                    ArmFaultError(
                        f"the arm on {self.url} reports fault code {fault} and cannot sample; "
                        "streaming resumes when the fault clears"
                    ),
                    logging.ERROR,
                )
