"""The emulated arm in a process of its own: what ``serve --emulator`` runs.

A real arm is a device of its own; its firmware does not share the daemon's interpreter. Run
inside the daemon, the emulator's sample generation (about a fifth of a core at 1 kHz) takes
turns at one GIL with the daemon's reader, store writer and event loop, and a trigger waits
for them. In a child process the arm has an interpreter of its own and still reaches the
daemon only through the wire protocol on a real pty, as hardware does.

The daemon keeps a control channel to the child for the ``/v1/emulator/*`` routes (move it,
press the probe or a button, read the reference truth): one request, one answer, in order.
The child is a fresh interpreter (``python -c``, the same executable and import path), so it
inherits none of the daemon's threads, sockets or store, and, unlike multiprocessing's
``spawn``, it never imports the caller's main module again (a script without an
``if __name__ == "__main__"`` guard, or one read from stdin, works). The arm is pickled to it
over a socket pair. It ends when asked, and by itself when the daemon is gone (its end of the
channel reads end-of-file), so even a ``kill -9`` of the daemon leaves no arm behind.
"""

from __future__ import annotations

import contextlib
import logging
import os
import pickle
import shutil
import signal
import socket
import subprocess
import sys
import threading
from collections.abc import Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np

from aacmm_daemon.emulator.options import EmulatorSetup
from aacmm_daemon.kinematics import ParameterSet

START_TIMEOUT_S = 60.0
"""How long a child may take to import, open its pty and answer (a loaded machine is slow)."""
STOP_TIMEOUT_S = 10.0
_BOOT = "import sys; from aacmm_daemon.emulator.process import main; main(int(sys.argv[1]))"
CONTROL_TIMEOUT_S = 30.0
"""How long a control may wait for its answer. An arm that does not answer a pose or a
trigger in that time is stuck: it is ended, and the controls say so (503), rather than holding
every emulator request after it forever."""

log = logging.getLogger(__name__)

_CONTROLS = frozenset(
    {
        "truth",
        "q_deg",
        "set_pose",
        "trigger",
        "true_point",
        "press",
        "release",
        "set_error_code",
        "set_encoder_error",
    }
)
"""What the daemon may ask of the arm: its true geometry and the controls a person has."""


class EmulatorProcessError(RuntimeError):
    """The emulated arm's process did not start, or it has ended."""


class ArmProcess:
    """An emulated arm on a pty at ``link``, served by a child process, and its controls.

    The controls mirror ``EmulatedArm``'s (the same names, arguments and errors), so the API
    does not care in which process the arm runs. They are safe to call from any thread.
    """

    def __init__(
        self,
        setup: EmulatorSetup,
        link: Path,
        *,
        log_level: str = "INFO",
        scratch: Path | None = None,
    ) -> None:
        """`scratch`: a directory made for the link, which the child removes when it ends,
        so that a daemon killed with kill -9 leaves nothing behind in /tmp either."""
        self._setup: EmulatorSetup | None = setup
        self.link = link
        self._log_level = log_level
        self._scratch = scratch
        self._connection: Connection | None = None
        self._process: subprocess.Popen[bytes] | None = None
        self._lock = threading.Lock()
        self.path: str | None = None
        """The pty's slave path the child opened (the symlink ``link`` points at it)."""
        self.seed = setup.arm.seed
        self.serial = setup.arm.serial
        self.control_timeout_s = CONTROL_TIMEOUT_S

    def start(self, timeout_s: float = START_TIMEOUT_S) -> str:
        """Start the child and wait until its pty is open; the slave path."""
        setup = self._setup
        if setup is None:
            raise RuntimeError("this ArmProcess was already started; make a new one")
        ours, theirs = socket.socketpair()
        # The child imports from where this process does (a checkout, a venv, a test's path).
        path = os.pathsep.join(entry for entry in sys.path if entry)
        try:
            process = subprocess.Popen(
                [sys.executable, "-c", _BOOT, str(theirs.fileno())],
                pass_fds=(theirs.fileno(),),
                stdin=subprocess.DEVNULL,
                env={**os.environ, "PYTHONPATH": path},
            )
        except OSError as exc:
            ours.close()
            raise EmulatorProcessError(f"cannot start the emulated arm's process: {exc}") from None
        finally:
            theirs.close()  # the child holds the only other end: it sees EOF if the daemon dies
        connection = Connection(ours.detach())
        self._connection, self._process = connection, process
        try:
            connection.send((setup, self.link, self._log_level, self._scratch))
        except (pickle.PicklingError, TypeError, AttributeError) as exc:
            connection.close()  # the child reads end-of-file instead of an arm, and ends
            self.stop()
            raise EmulatorProcessError(
                f"the emulated arm cannot be handed to a process of its own: {exc}"
            ) from None
        self._setup = None  # the arm is the child's now; this copy would only go stale
        try:
            if not connection.poll(timeout_s):
                raise EmulatorProcessError(f"the emulated arm did not start in {timeout_s:g} s")
            outcome, detail = connection.recv()
        except (EOFError, OSError):
            outcome, detail = "failed", "the emulated arm's process ended while starting"
        except EmulatorProcessError:
            self.stop()
            raise
        if outcome != "ready":
            self.stop()
            raise EmulatorProcessError(detail)
        self.path = detail
        return detail

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> None:
        """Ask the child to close its pty and end; safe to call twice."""
        connection, process = self._connection, self._process
        if process is None or connection is None:
            return
        with self._lock:
            with contextlib.suppress(OSError):  # it may have ended already
                connection.send(("stop", ()))
            connection.close()
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            log.warning("the emulated arm's process did not stop in %g s: killing it", timeout_s)
            process.kill()
            process.wait()
        self._process = None

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    @property
    def pid(self) -> int | None:
        return None if self._process is None else self._process.pid

    # -- the controls (EmulatedArm's) -------------------------------------------------------
    @property
    def truth(self) -> ParameterSet:
        """The arm's true geometry (with its thermal block when it has a temperature profile),
        on which the emulator's scenarios are planned."""
        return self._call("truth")

    def q_deg(self) -> np.ndarray:
        return self._call("q_deg")

    def set_pose(self, q_deg: Sequence[float] | np.ndarray) -> None:
        self._call("set_pose", q_deg)

    def trigger(self) -> int:
        return self._call("trigger")

    def true_point(self) -> np.ndarray:
        return self._call("true_point")

    def press(self, button: int) -> None:
        self._call("press", button)

    def release(self, button: int) -> None:
        self._call("release", button)

    def set_error_code(self, code: int) -> None:
        self._call("set_error_code", code)

    def set_encoder_error(self, joint: int, active: bool = True) -> None:
        self._call("set_encoder_error", joint, active)

    def _call(self, name: str, *args: Any) -> Any:
        with self._lock:
            connection = self._connection
            if connection is None or connection.closed:
                raise EmulatorProcessError("the emulated arm is not running")
            try:
                connection.send((name, args))
                if not connection.poll(self.control_timeout_s):
                    self._abandon(name)
                outcome, value = connection.recv()
            except (EOFError, OSError):
                process = self._process
                code = None if process is None else process.poll()
                raise EmulatorProcessError(
                    f"the emulated arm's process has ended (exit code {code})"
                ) from None
        if outcome == "error":
            raise value
        return value

    def _abandon(self, name: str) -> None:
        """End a child that did not answer (with `_lock` held): its late answer would put the
        channel out of step, so the channel closes and the arm with it."""
        log.error(
            "the emulated arm did not answer %s in %g s: ending its process",
            name,
            self.control_timeout_s,
        )
        assert self._connection is not None and self._process is not None
        self._connection.close()
        self._process.kill()
        self._process.wait(STOP_TIMEOUT_S)
        raise EmulatorProcessError(
            f"the emulated arm did not answer in {self.control_timeout_s:g} s and was ended"
        )


def main(fd: int) -> None:
    """The child's entry point: its end of the channel is `fd`; the arm comes first."""
    # The daemon stops the arm itself; a Ctrl-C or a SIGTERM to the whole group must not kill
    # the arm under a daemon that is still shutting down.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    connection = Connection(fd)
    try:
        setup, link, log_level, scratch = connection.recv()
    except (EOFError, OSError):
        return  # the daemon could not hand the arm over, or is gone
    try:
        serve_arm(setup, link, connection, log_level)
    finally:
        if scratch is not None:
            shutil.rmtree(scratch, ignore_errors=True)


def serve_arm(setup: EmulatorSetup, link: Path, connection: Connection, log_level: str) -> None:
    """The child's whole life: open the pty, serve the arm, answer controls until told to stop
    or until the daemon's end of the channel closes."""
    from aacmm_daemon.emulator.port import PtyEmulator
    from aacmm_daemon.emulator.trigger_timer import TriggerTimer
    from aacmm_daemon.logs import configure_logging

    configure_logging(log_level)
    arm = setup.arm
    port = PtyEmulator(arm, link=link, faults=setup.faults)
    try:
        port.start()
    except OSError as exc:
        connection.send(("failed", f"cannot open a pty for the emulated arm at {link}: {exc}"))
        return
    every = setup.options.trigger_every_s
    timer = None if every is None else TriggerTimer(arm, every).start()
    try:
        connection.send(("ready", port.path))
        while True:
            try:
                name, args = connection.recv()
            except (EOFError, OSError):
                return  # the daemon is gone
            if name == "stop":
                return
            outcome, value = _answer(arm, name, args)
            try:
                connection.send((outcome, value))
            except (pickle.PicklingError, TypeError, AttributeError):
                connection.send(("error", EmulatorProcessError(f"{name}: {value!r}")))
    finally:
        if timer is not None:
            timer.stop()
        port.stop()


def _answer(arm: Any, name: str, args: tuple[Any, ...]) -> tuple[str, Any]:
    if name not in _CONTROLS:
        return "error", EmulatorProcessError(f"the emulated arm has no control {name!r}")
    try:
        value = getattr(arm, name)
        return "ok", value(*args) if callable(value) else value
    except Exception as exc:  # the arm's own errors (bad pose, bad button) go back as they are
        return "error", exc
