"""The I++ DME protocol of one client connection, without I/O: lines in, lines out.

`receive(line)` answers one CommandLine with its whole transaction (`&`, data `#`, errors `!`,
`%`): every method of this server completes at once, so transactions never overlap and their
order is the order of the commands. `hit()` and `moved()` turn probe triggers and live
points into events: the manual-hit event `E0000 # PtMeas(...)` in the format of the last
OnPtMeasReport, and the reports of the OnMoveReportE daemon under its own tag.

Session rules (6.3.1): outside a session only StartSession and EndSession are accepted. After
an error of severity 2 or more only GetErrStatusE, GetXtdErrStatus, ClearAllErrors (and
EndSession, StopDaemon, StopAllDaemons, AbortE) are; the others get 0514. After AbortE the
next command must be ClearAllErrors. A malformed line gets the spec's syntax error and
changes nothing else.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from aacmm_daemon.ippdme.commands import COMMANDS, Result
from aacmm_daemon.ippdme.errors import (
    ERROR_PROCESSING,
    ILLEGAL_TAG,
    INCORRECT_ARGUMENTS,
    PROTOCOL_ERROR,
    UNSUPPORTED_COMMAND,
    USE_CLEAR_ALL_ERRORS,
    DmeError,
    error_line,
)
from aacmm_daemon.ippdme.machine import Hit, Machine
from aacmm_daemon.ippdme.reports import DEFAULT_HIT_REPORT, format_items
from aacmm_daemon.ippdme.state import SessionState
from aacmm_daemon.ippdme.syntax import SERVER_TAG, Command, SyntaxFault, parse_command

log = logging.getLogger(__name__)

DME_VERSION = "1.4"
"""What GetDMEVersion reports: this server follows I++ DME 1.4.3."""

IN_ERROR = frozenset(
    {
        "GetErrStatusE",
        "GetXtdErrStatus",
        "ClearAllErrors",
        "EndSession",
        "StopDaemon",
        "StopAllDaemons",
        "AbortE",
    }
)


class ProtocolSession:
    """One connection's protocol state."""

    def __init__(self, machine: Machine, *, wall_clock: Callable[[], float] = time.time) -> None:
        self.state = SessionState(machine, clock=wall_clock)
        self.active = False
        self.error: DmeError | None = None
        self.aborted = False
        self.errors_sent = 0

    @property
    def listening(self) -> bool:
        """Whether probe triggers become events for this client now."""
        return self.active and self.state.user_enabled

    # -- commands ------------------------------------------------------------------------
    def receive(self, line: str) -> list[str]:
        """The response lines for one command line (without its CR LF)."""
        try:
            command = parse_command(line)
        except SyntaxFault as fault:
            return self._fault(fault, line)
        if command.tag in self.state.daemons:
            return self._fault(
                SyntaxFault(ILLEGAL_TAG, SERVER_TAG, f"{command.tag} is a running daemon's"), line
            )
        lines = [f"{command.tag} &"]
        try:
            result = self._execute(command)
        except DmeError as exc:
            result = [exc]
        except Exception:  # a fault of this server must not end the client's connection
            log.exception("I++ command %r failed", line)
            result = [DmeError(ERROR_PROCESSING, command.method)]
        for item in result:
            if isinstance(item, DmeError):
                lines.append(self._error(command.tag, item, command.method))
            else:
                lines.append(f"{command.tag} # {item}")
        lines.append(f"{command.tag} %")
        return lines

    def overlong(self) -> list[str]:
        """A line longer than the spec's 65536 characters was discarded."""
        return [self._error(SERVER_TAG, DmeError(PROTOCOL_ERROR), "line too long")]

    def _fault(self, fault: SyntaxFault, line: str) -> list[str]:
        error = self._error(fault.tag, DmeError(fault.code), line)
        if fault.tag == SERVER_TAG:
            return [error]
        return [f"{fault.tag} &", error, f"{fault.tag} %"]

    def _error(self, tag: str, error: DmeError, cause: str) -> str:
        self.errors_sent += 1
        if error.severity >= 2 and self.error is None:
            self.error = error
        return error_line(tag, error.code, cause)

    def _execute(self, command: Command) -> Result:
        method = command.method
        if self.aborted and method != "ClearAllErrors":
            raise DmeError(USE_CLEAR_ALL_ERRORS, method)
        if method == "StartSession":
            return self._start(command)
        if method == "EndSession":
            self._no_args(command)
            self.end()
            return []
        if not self.active:
            raise DmeError(PROTOCOL_ERROR, method)
        if self.error is not None and method not in IN_ERROR:
            raise DmeError(USE_CLEAR_ALL_ERRORS, method)
        if method in ("ClearAllErrors", "GetErrStatusE", "GetXtdErrStatus", "GetDMEVersion"):
            return self._status(command)
        if method == "AbortE":
            self._no_args(command)
            self.aborted = True
            return []
        handler = COMMANDS.get(method)
        if handler is None:
            raise DmeError(UNSUPPORTED_COMMAND, method)
        return handler(self.state, command)

    @staticmethod
    def _no_args(command: Command) -> None:
        if command.args:
            raise DmeError(INCORRECT_ARGUMENTS, command.method)

    def _start(self, command: Command) -> Result:
        self._no_args(command)
        if self.active:
            raise DmeError(PROTOCOL_ERROR, command.method)
        self.active = True
        self.error, self.aborted = None, False
        self.state.hit_report = DEFAULT_HIT_REPORT
        self.state.found = None
        return []

    def end(self) -> None:
        """EndSession (also when the connection goes): no daemon, no event after it."""
        self.active = False
        self.state.daemons.clear()
        self.state.user_enabled = False

    def _status(self, command: Command) -> Result:
        self._no_args(command)
        method = command.method
        if method == "ClearAllErrors":
            self.error, self.aborted = None, False
            return []
        if method == "GetErrStatusE":
            return [f"ErrStatus({int(self.error is not None)})"]
        if method == "GetDMEVersion":
            return [f'DMEVersion("{DME_VERSION}")']
        result: Result = ["IsHomed(1)", f"IsUserEnabled({int(self.state.user_enabled)})"]
        if self.error is not None:
            result.append(DmeError(self.error.code, self.error.method))
        return result

    # -- events --------------------------------------------------------------------------
    def hit(self, hit: Hit, radius_mm: float, host_time: float, replayed: bool) -> list[str]:
        """The manual-hit event for one probe trigger, if this client listens for it.

        A trigger the arm re-sends after a reconnect is forwarded only if it happened after
        the user was enabled: a hit nobody listened for is never invented later.
        """
        if not self.listening:
            return []
        if replayed and host_time < self.state.user_enabled_at:
            return []
        try:
            body = format_items(self.state.hit_report, hit, self.state.csy, radius_mm)
        except ValueError:
            return [self._error(SERVER_TAG, DmeError(ERROR_PROCESSING), "PtMeas")]
        return [f"{SERVER_TAG} # PtMeas({body})"]

    def key_press(self, name: str) -> list[str]:
        """The KeyPress server event (9.5.1) for an arm button, if this client listens."""
        return [f'{SERVER_TAG} # KeyPress("{name}")'] if self.listening else []

    def moved(self, hit: Hit, now: float) -> list[str]:
        """OnMoveReportE reports due at monotonic time `now` for the live position `hit`."""
        lines = []
        for daemon in self.state.daemons.values():
            if not daemon.due(hit, now):
                continue
            try:
                body = format_items(daemon.items, hit, self.state.csy, None)
            except ValueError:
                continue
            daemon.last_time, daemon.last_xyz, daemon.forced = now, hit.xyz_mm, False
            lines.append(f"{daemon.tag} # {body}")
        return lines
