"""The composition root: the one place where the daemon's parts are built and wired together.

Settings -> Store -> PointPipeline (whose trigger sink is the capture service) -> the one
CompensationModel, given to the parameter service (which loads the active set: the nominal
set, stored as set 1 and activated on the first start) and to ArmLink -> in emulator mode, the
emulated arm in a process of its own, on a pty -> ArmLink -> AppContext -> FastAPI app -> uvicorn.

Start-up tells systemd READY once the API is listening and the arm is connected, or once the
API is listening and the arm has not appeared within a few seconds (the daemon keeps waiting
for it); the watchdog is pinged while the reader thread lives. SIGTERM stops gracefully: the
live streams end, uvicorn finishes the requests in flight, the link stops streaming and closes
the port, and the store commits what is queued and closes.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import logging
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import uvicorn

from aacmm_daemon import notification
from aacmm_daemon.api import AppContext, SecurityPolicy, create_app, is_loopback_host
from aacmm_daemon.api.connections import (
    ConnectionGate,
    descriptor_budget,
    exception_handler,
    guarded_protocols,
)
from aacmm_daemon.api.read_limits import ReadLimit
from aacmm_daemon.config import Settings
from aacmm_daemon.driver import ArmLink, CompensationModel, LinkTiming, PointPipeline
from aacmm_daemon.emulator.options import EmulatorSetup
from aacmm_daemon.emulator.process import ArmProcess, EmulatorProcessError
from aacmm_daemon.inspection import InspectionLinks
from aacmm_daemon.kinematics import ParameterSet
from aacmm_daemon.observations_io import ObservationFileError, read_parameter_set
from aacmm_daemon.services import CalibrationService, CaptureService, ParameterService
from aacmm_daemon.store import Store

log = logging.getLogger(__name__)

STORE_FILE = "aacmm.sqlite3"
READY_WAIT_S = 3.0
STATUS_POLL_S = 1.0
GRACEFUL_SHUTDOWN_S = 3.0
LOOP_STALL_S = 5.0 * STATUS_POLL_S
LISTEN_BACKLOG = 2048
"""Connections the kernel queues before accept (capped by net.core.somaxconn): a burst of a
thousand connects must not overflow it, or clients wait a whole SYN retransmit (1 s)."""
WS_MAX_MESSAGE_BYTES = 64 * 1024  # clients only ever send small control messages
GIL_SWITCH_INTERVAL_S = 0.0005
"""A trigger crosses three threads (reader, store writer, event loop), each woken by I/O and
then waiting for the GIL while another one computes. Python's default of 5 ms bounds each such
wait; 0.5 ms took trigger -> WebSocket from about 5.0/9.0 ms to 4.1-4.3/7.5-8.6 ms (p50/p99)
when the emulated arm still ran in the daemon's interpreter, at 1 kHz."""


class DaemonError(Exception):
    """The daemon cannot start; the message says what to fix."""


class _Server(uvicorn.Server):
    """uvicorn without its own signal handling: the daemon decides what a signal does."""

    @contextlib.contextmanager
    def capture_signals(self) -> Iterator[None]:
        yield


def load_nominal(settings: Settings) -> ParameterSet:
    path = settings.nominal_parameters
    if path is None:
        return ParameterSet.nominal()
    try:
        return read_parameter_set(path)
    except ObservationFileError as exc:
        raise DaemonError(f"nominal_parameters: {exc}") from None


def event_loop_factory(wanted: bool) -> Callable[[], asyncio.AbstractEventLoop] | None:
    """uvloop's loop when wanted and installed (uvicorn[standard] brings it): cheaper I/O per
    request than asyncio's selector loop; None: asyncio's own."""
    if not wanted:
        return None
    try:
        import uvloop
    except ImportError:
        return None
    return uvloop.new_event_loop


def listen_socket(host: str, port: int) -> socket.socket:
    """Bind before uvicorn starts, so a busy port is a clear error and port 0 is known.

    The socket is made with the explicit IPPROTO_TCP of getaddrinfo: asyncio turns Nagle off
    (TCP_NODELAY) only on connections of such sockets, and with Nagle on, a keep-alive client
    waits 40 ms (delayed ACK) for every response body sent after its headers.
    """
    try:
        family, kind, proto, _, address = socket.getaddrinfo(
            host, port, type=socket.SOCK_STREAM, proto=socket.IPPROTO_TCP
        )[0]
        sock = socket.socket(family, kind, proto)
    except OSError as exc:
        raise DaemonError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
        sock.listen(LISTEN_BACKLOG)
    except OSError as exc:
        sock.close()
        raise DaemonError(f"cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    return sock


class Daemon:
    """Builds everything from `settings` and runs it; `run()` blocks until stopped."""

    def __init__(self, settings: Settings, emulator: EmulatorSetup | None = None) -> None:
        token = None if settings.api_token is None else settings.api_token.get_secret_value()
        if token is None and not is_loopback_host(settings.host):
            raise DaemonError(
                f"refusing to listen on {settings.host}, which is not a loopback address, "
                "without an API token: set AACMM_API_TOKEN or listen on 127.0.0.1"
            )
        if emulator is None and not settings.serial_device:
            raise DaemonError("no arm to talk to: give --serial DEVICE or --emulator")
        self.settings = settings
        self.security = SecurityPolicy(
            api_token=token,
            cors_origins=tuple(settings.cors_origins),
            max_body_bytes=settings.max_body_bytes,
            listen_host=settings.host,
            allowed_hosts=tuple(settings.allowed_hosts),
            allowed_origins=tuple(settings.allowed_origins),
        )
        self._emulator = emulator
        self._arm: ArmProcess | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: _Server | None = None
        self._context: AppContext | None = None
        self._stop_requested = threading.Event()
        self._loop_beat = time.monotonic()
        self.port: int | None = None
        self.inspection: InspectionLinks | None = None
        self.listening = threading.Event()

    @property
    def context(self) -> AppContext | None:
        return self._context

    @property
    def base_url(self) -> str:
        """Where a browser on this machine reaches the API (IPv6 literals in brackets)."""
        host = self.settings.host
        return f"http://{f'[{host}]' if ':' in host else host}:{self.port}"

    def stop(self) -> None:
        """Ask the daemon to stop gracefully; safe from any thread, and before run()."""
        self._stop_requested.set()
        loop = self._loop
        if loop is not None:
            with contextlib.suppress(RuntimeError):
                loop.call_soon_threadsafe(self._begin_shutdown)

    def run(self) -> int:
        """Start, serve until SIGTERM/SIGINT or stop(), shut down; the exit code."""
        settings = self.settings
        with contextlib.ExitStack() as stack:
            stack.callback(sys.setswitchinterval, sys.getswitchinterval())
            sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
            sock = stack.enter_context(listen_socket(settings.host, settings.http_port))
            self.port = sock.getsockname()[1]
            store = Store(Path(settings.data_dir) / STORE_FILE)
            stack.callback(store.close)
            capture = CaptureService(store, max_age_s=max(1.0, 4 * settings.stale_timeout_s))
            # A trigger is committed by the store's writer, which then announces it.
            pipeline = PointPipeline(trigger_sink=capture.record_trigger)
            stack.callback(pipeline.close)
            model = CompensationModel()  # the active set: the link reads it, the service swaps it
            model.temperatures.configure(
                max_drift_k=settings.temperature_max_drift_k,
                max_rate_k_per_min=settings.temperature_max_rate_k_per_min,
                refuse_triggers=settings.temperature_refuse_triggers,
                interval_ms=settings.temperature_report_interval_ms,
            )
            capture.temperatures = lambda: model.temperatures.readings
            parameters = ParameterService(store, model)
            active = parameters.ensure_active(load_nominal(settings))
            log.info("active parameter set: %d (%s)", active.id, active.source)
            url, rate_hz = self._arm_url(stack)
            link = ArmLink(
                url,
                pipeline,
                model=model,
                baudrate=settings.baudrate,
                timing=LinkTiming(rate_hz=rate_hz, stale_timeout_s=settings.stale_timeout_s),
                delivered_events=store.known_boots(),
                on_contact=store.record_boot,
            )
            link.start()
            stack.callback(link.stop)
            self._context = AppContext(
                store=store,
                pipeline=pipeline,
                link=link,
                parameters=parameters,
                capture=capture,
                calibrations=CalibrationService(store, parameters, link.encoder_steps_deg),
                url=url,
                emulator=self._arm,
                security=self.security,
                read_limit=None
                if settings.read_rate_limit_hz == 0
                else ReadLimit(
                    settings.read_rate_limit_hz, settings.read_burst, settings.read_max_wait_s
                ),
            )
            self._context.connections = self._connection_gate()
            watchdog = notification.Watchdog(self._healthy)
            stack.callback(watchdog.stop)
            # The import-time heap (FastAPI, pydantic, numpy, scipy) lives as long as the
            # daemon: frozen, a full collection no longer walks it (about 110 ms a time, which
            # stalled whatever thread it came on: a trigger, a calibration, the stream).
            gc.collect()
            gc.freeze()
            stack.callback(gc.unfreeze)
            with asyncio.Runner(loop_factory=event_loop_factory(settings.uvloop)) as runner:
                runner.run(self._serve(sock, watchdog))
            log.info("stopping: closing the arm link and the store")
        log.info("stopped")
        return 0

    def _connection_gate(self) -> ConnectionGate:
        settings = self.settings
        limit = descriptor_budget(settings.max_connections)
        if limit < settings.max_connections:
            log.warning(
                "max_connections lowered from %d to %d to fit the file-descriptor limit "
                "(raise LimitNOFILE= in the unit for more)",
                settings.max_connections,
                limit,
            )
        return ConnectionGate(
            max_connections=limit,
            max_per_client=min(limit, settings.max_connections_per_client),
            header_timeout_s=settings.header_timeout_s,
        )

    def _arm_url(self, stack: contextlib.ExitStack) -> tuple[str, int]:
        """The serial URL to open (the emulator's pty symlink in emulator mode) and the rate."""
        settings, setup = self.settings, self._emulator
        if setup is None:
            return str(settings.serial_device), settings.stream_rate_hz
        link, scratch = setup.options.link, None
        if link is None:
            scratch = Path(tempfile.mkdtemp(prefix="aacmm-emulator-"))
            stack.callback(shutil.rmtree, scratch, ignore_errors=True)
            link = scratch / "arm"
        # The arm runs in a process of its own, as a real arm is a device of its own.
        arm = ArmProcess(setup, link, log_level=settings.log_level, scratch=scratch)
        try:
            path = arm.start()
        except EmulatorProcessError as exc:
            raise DaemonError(str(exc)) from None
        stack.callback(arm.stop)
        self._arm = arm
        log.info("emulated arm %s on %s (symlink %s)", arm.serial, path, link)
        return str(link), min(settings.stream_rate_hz, setup.options.rate_hz)

    async def _serve(self, sock: socket.socket, watchdog: notification.Watchdog) -> None:
        assert self._context is not None
        config = uvicorn.Config(
            create_app(self._context),
            host=self.settings.host,
            port=self.port or 0,
            log_config=None,
            access_log=False,
            lifespan="on",
            timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_S,
            ws_max_size=WS_MAX_MESSAGE_BYTES,
            # The live stream is many small JSON messages: deflating each costs more CPU than
            # the loopback or LAN bandwidth it saves, so it is not offered.
            ws_per_message_deflate=False,
            timeout_keep_alive=self.settings.keepalive_timeout_s,  # type: ignore[arg-type]
            proxy_headers=False,  # no proxy in front: X-Forwarded-For would be a local lie
        )
        config.load()
        gate = self._context.connections
        assert gate is not None
        config.http_protocol_class, config.ws_protocol_class = guarded_protocols(
            gate, config.http_protocol_class, config.ws_protocol_class
        )
        self._server = server = _Server(config)
        self._loop = asyncio.get_running_loop()
        self._loop.set_exception_handler(exception_handler(gate))
        self._install_signal_handlers()
        if self._stop_requested.is_set():
            return
        serving = asyncio.create_task(self._uvicorn(server, sock))
        while not server.started and not serving.done():
            await asyncio.sleep(0.01)
        if not server.started:
            await serving
            raise DaemonError("the HTTP server did not start (see the log above)")
        self.inspection = inspection = InspectionLinks(self.settings, self._context)
        try:
            await inspection.start()
        except OSError as exc:
            server.should_exit = True
            await serving
            raise DaemonError(
                f"cannot serve I++ DME on {self.settings.ippdme_host}:"
                f"{self.settings.ippdme_port}: {exc.strerror or exc}"
            ) from None
        self.listening.set()
        url = self.base_url
        log.info("API listening on %s/ (console: %s/, API docs: %s/docs)", url, url, url)
        status = asyncio.create_task(self._announce(watchdog))
        try:
            await serving
        finally:
            status.cancel()
            await inspection.close()
            self._loop = None

    @staticmethod
    async def _uvicorn(server: _Server, sock: socket.socket) -> None:
        try:
            await server.serve(sockets=[sock])
        except SystemExit:
            log.error("uvicorn exited during start-up")

    async def _announce(self, watchdog: notification.Watchdog) -> None:
        """READY (connected, or still waiting), then the link state in STATUS as it changes."""
        assert self._context is not None
        link = self._context.link
        deadline = asyncio.get_running_loop().time() + READY_WAIT_S
        while not (connected := link.wait_connected(0)):
            if asyncio.get_running_loop().time() > deadline:
                break
            await asyncio.sleep(0.02)
        notification.notify_ready(self._status(connected))
        self._loop_beat = time.monotonic()
        watchdog.start()
        while True:
            await asyncio.sleep(STATUS_POLL_S)
            self._loop_beat = time.monotonic()
            now = link.stats().connected
            if now != connected:
                connected = now
                log.info("arm %s", "connected" if now else "disconnected; waiting for it")
                notification.notify_status(self._status(connected))

    def _healthy(self) -> bool:
        """What the systemd watchdog vouches for: the reader thread lives and the event loop
        still turns (a wedged loop would leave the API dead behind a live reader)."""
        if self._context is None or not self._context.reader_alive():
            return False
        return time.monotonic() - self._loop_beat < LOOP_STALL_S

    def _status(self, connected: bool) -> str:
        assert self._context is not None
        where = f"API on {self.settings.host}:{self.port}"
        if connected:
            stats = self._context.link.stats()
            return f"{where}; arm {stats.serial} connected ({stats.frame_rate_hz:.0f} Hz)"
        return f"{where}; waiting for the arm on {self._context.url}"

    def _install_signal_handlers(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return
        assert self._loop is not None
        for sig in (signal.SIGTERM, signal.SIGINT):
            self._loop.add_signal_handler(sig, self._begin_shutdown)

    def _begin_shutdown(self) -> None:
        """On the loop: end the live streams first so uvicorn is not kept waiting by them."""
        self._stop_requested.set()
        notification.notify_stopping()
        if self._context is not None:
            self._context.streams.close_all()
        if self._server is not None:
            if self._server.should_exit:
                self._server.force_exit = True
            self._server.should_exit = True
