"""Benchmarks' daemon processes: `aacmm-daemon serve` (on its emulated arm or on a serial arm)
and a bare `aacmm-daemon emulate` arm, each in a process of its own, as deployed.

Used by api_latency.py, service_load.py and ippdme_latency.py.
"""

from __future__ import annotations

import os
import re
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

REPO_ROOT = Path(__file__).resolve().parent.parent
LISTENING = re.compile(r"API listening on http://127\.0\.0\.1:(\d+)/")


@contextmanager
def emulated_arm(trigger_every_s: float) -> Iterator[str]:
    """The emulator in a process of its own, as a real arm is a device of its own, firing the
    probe every ``trigger_every_s``; yields its pty."""
    argv = ["emulate", "--pty", "--pose", "10,20,30,40,50,60"]
    argv += ["--trigger-every", str(trigger_every_s)]
    process = subprocess.Popen(
        [sys.executable, "-m", "aacmm_daemon", *argv],
        cwd=REPO_ROOT,
        env={**os.environ, "PYTHONPATH": str(REPO_ROOT)},
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        first = process.stdout.readline() if process.stdout is not None else ""
        if not first.startswith("PTY "):
            raise SystemExit(f"the emulator did not start: {first!r}")
        yield first.split(maxsplit=1)[1].strip()
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(30)


@contextmanager
def daemon(
    rate_hz: int,
    workdir: Path,
    settings: dict[str, str] | None = None,
    nofile: int | None = None,
    serial: str | None = None,
) -> Iterator[tuple[str, int]]:
    """A daemon process on a free port, with extra AACMM_* `settings` and a `nofile` limit
    (as LimitNOFILE= in the unit sets it), on its own emulator or on the arm at `serial`;
    yields its base URL and process id."""
    workdir.mkdir(parents=True, exist_ok=True)
    config = workdir / "config.toml"
    config.write_text("")
    log = workdir / "daemon.log"
    environment = {k: v for k, v in os.environ.items() if not k.startswith("AACMM_")}
    environment.update(PYTHONPATH=str(REPO_ROOT), AACMM_STREAM_RATE_HZ=str(rate_hz))
    environment.update(settings or {})
    argv = ["serve", "--emulator", "--rate", str(rate_hz), "--pose", "10,20,30,40,50,60"]
    if serial is not None:
        argv = ["serve", "--serial", serial]
    argv += ["--http-port", "0", "--data-dir", str(workdir / "data"), "--config", str(config)]
    with log.open("w") as stderr:
        process = subprocess.Popen(
            [sys.executable, "-m", "aacmm_daemon", *argv],
            cwd=REPO_ROOT,
            env=environment,
            stdout=subprocess.DEVNULL,
            stderr=stderr,
            preexec_fn=None if nofile is None else lambda: _nofile(nofile),
        )
    try:
        deadline = time.monotonic() + 60
        while not (match := LISTENING.search(log.read_text())):
            if process.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"the daemon did not start:\n{log.read_text()}")
            time.sleep(0.05)
        base = f"http://127.0.0.1:{match.group(1)}"
        with httpx.Client(base_url=base) as http:
            while not http.get("/healthz").json()["connected"]:
                time.sleep(0.05)
        yield base, process.pid
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(30)


def _nofile(limit: int) -> None:
    resource.setrlimit(resource.RLIMIT_NOFILE, (limit, limit))
