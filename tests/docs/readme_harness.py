"""Run the README's shell examples, in order, against a fresh daemon on the emulated arm.

A fenced block tagged ```sh or ```bash is an example to run; ```text blocks are transcripts
and are never run. A comment on the line just before the fence marks a block that must not
run here, and the harness reports it as skipped with the reason:

    <!-- needs-arm -->              the example talks to a real arm
    <!-- skip: REASON -->           anything else (it starts the daemon itself, runs the suite)

Each block runs in its own `bash -eu -o pipefail`, as a reader pasting it into a terminal
would, with the project's venv first on PATH (so `aacmm-daemon` and `python` are the
project's), `AACMM_URL` pointing at the daemon, and a scratch working directory in which the
repository's top-level directories are linked, so relative paths in the README work and
files the examples write land in the scratch directory. A block fails when it exits non-zero
or prints an RFC 9457 problem document (an HTTP error that `curl -s` would let pass).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
RUN_LANGUAGES = ("sh", "bash")
START_TIMEOUT_S = 60.0
BLOCK_TIMEOUT_S = 120.0
PROBLEM = re.compile(r'"type"\s*:\s*"urn:aacmm-daemon:problem:')
MARKER = re.compile(r"<!--\s*(needs-arm|skip:\s*(?P<reason>.*?))\s*-->")
FENCE = re.compile(r"^```(?P<lang>[\w+-]*)\s*$")
LISTENING = re.compile(r"API listening on (?P<url>http://\S+?)/? ")
STREAMING = "-> streaming"


@dataclass(frozen=True)
class Block:
    """One fenced block of the README: its language, first line number and text."""

    language: str
    line: int
    code: str
    skip_reason: str | None = None

    @property
    def runs(self) -> bool:
        return self.language in RUN_LANGUAGES

    def label(self) -> str:
        first = next((ln for ln in self.code.splitlines() if ln.strip()), "")
        return f"README.md:{self.line} {first.strip()[:60]}"


def blocks(text: str) -> list[Block]:
    """Every fenced block in document order, with the skip marker just above it, if any."""
    found: list[Block] = []
    lines = text.splitlines()
    index = 0
    while index < len(lines):
        opening = FENCE.match(lines[index])
        if opening is None:
            index += 1
            continue
        start = index
        index += 1
        body: list[str] = []
        while index < len(lines) and not lines[index].startswith("```"):
            body.append(lines[index])
            index += 1
        if index == len(lines):
            raise ValueError(f"README.md:{start + 1}: the fenced block is never closed")
        index += 1
        previous = next((ln for ln in reversed(lines[:start]) if ln.strip()), "")
        marker = MARKER.search(previous)
        reason = None
        if marker is not None:
            reason = marker["reason"] or "needs a real arm"
        found.append(Block(opening["lang"], start + 2, "\n".join(body) + "\n", reason))
    return found


def shell_blocks(path: Path = README) -> list[Block]:
    return [block for block in blocks(path.read_text(encoding="utf-8")) if block.runs]


def clean_environment(venv_bin: Path, url: str) -> dict[str, str]:
    """The reader's shell: no AACMM_* setting of the developer leaks in; the venv first."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("AACMM_", "NOTIFY_"))}
    env["PATH"] = f"{venv_bin}{os.pathsep}{env.get('PATH', '')}"
    env["AACMM_URL"] = url
    env.pop("PYTHONPATH", None)
    return env


@dataclass
class DaemonProcess:
    """`aacmm-daemon serve --emulator` in its own process; its log is kept for failures."""

    process: subprocess.Popen[str]
    url: str = ""
    log: list[str] = field(default_factory=list)

    def tail(self, lines: int = 40) -> str:
        return "\n".join(self.log[-lines:])


@contextmanager
def fresh_daemon(data_dir: Path, *options: str) -> Iterator[DaemonProcess]:
    """A daemon on a fresh data directory and a free port, once it listens and streams.

    Readiness is read from the daemon's own log lines (the listening URL, the link reaching
    `streaming`), so no port is guessed and nothing waits on a clock."""
    venv_bin = Path(sys.executable).parent
    command = [
        str(venv_bin / "aacmm-daemon"),
        "serve",
        "--emulator",
        "--data-dir",
        str(data_dir),
        "--http-port",
        "0",
        "--log-level",
        "INFO",
        *options,
    ]
    process = subprocess.Popen(
        command,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env=clean_environment(venv_bin, ""),
    )
    daemon = DaemonProcess(process)
    ready = threading.Event()
    streaming = threading.Event()

    def read_log() -> None:
        assert process.stderr is not None
        for line in process.stderr:
            daemon.log.append(line.rstrip("\n"))
            listening = LISTENING.search(line)
            if listening is not None:
                daemon.url = listening["url"]
                ready.set()
            if STREAMING in line:
                streaming.set()
        ready.set()  # the daemon exited: stop waiting
        streaming.set()

    reader = threading.Thread(target=read_log, name="readme-daemon-log", daemon=True)
    reader.start()
    try:
        if not (ready.wait(START_TIMEOUT_S) and streaming.wait(START_TIMEOUT_S)):
            raise RuntimeError(f"the daemon did not start in time:\n{daemon.tail()}")
        if not daemon.url or process.poll() is not None:
            raise RuntimeError(f"the daemon did not start:\n{daemon.tail()}")
        yield daemon
    finally:
        process.terminate()
        try:
            process.wait(30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(30)
        reader.join(30)


def scratch_directory(path: Path) -> Path:
    """A working directory that sees the repository's top level, read-only in spirit."""
    path.mkdir(parents=True, exist_ok=True)
    for entry in ROOT.iterdir():
        if entry.name.startswith(".") or entry.name == "README.md":
            continue
        link = path / entry.name
        if not link.exists():
            link.symlink_to(entry)
    return path


@dataclass(frozen=True)
class Outcome:
    returncode: int
    output: str

    def problem(self) -> str | None:
        """What went wrong, for the failure message, or None."""
        if self.returncode != 0:
            return f"exit status {self.returncode}"
        if PROBLEM.search(self.output):
            return "an HTTP error (problem document) in the output"
        return None


def run_block(block: Block, url: str, workdir: Path) -> Outcome:
    """Run one block in bash with the reader's environment; stdout and stderr together."""
    completed = subprocess.run(
        ["bash", "-eu", "-o", "pipefail", "-c", block.code],
        cwd=workdir,
        env=clean_environment(Path(sys.executable).parent, url),
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=BLOCK_TIMEOUT_S,
        check=False,
    )
    return Outcome(completed.returncode, completed.stdout)
