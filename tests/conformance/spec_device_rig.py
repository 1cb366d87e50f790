"""The conformance rig: builds spec_device.c (an arm written from SPEC.md alone), runs it on a
new pty, and talks to it as a bare host made of pyserial and `firmware_protocol` only.

The device's configuration deliberately avoids the defaults a host might hard-code: 2 MHz
clock, counts per rev that differ per joint, a pose that includes the +180 degree boundary.
"""

from __future__ import annotations

import math
import queue
import re
import shutil
import signal
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import serial
from waiting import wait_for as poll

from aacmm_daemon.driver import ArmLink, LinkTiming, PointBatch, PointPipeline, TriggerEvent
from firmware_protocol import Ack, Frame, HostMessage, Nak, StreamDecoder, encode

SOURCE = Path(__file__).with_name("spec_device.c")

COUNTS_PER_REV = (1 << 24, 1 << 24, 1 << 20, 1 << 24, 5_000_000, 1 << 24)
POSE_DEG = (12.5, -47.25, 95.0, -170.0, 33.3, 180.0)


def counts_for(pose_deg: tuple[float, ...], counts_per_rev: tuple[int, ...]) -> tuple[int, ...]:
    """Encoder counts of a pose: the inverse of SPEC.md section 7 SAMPLE's angle formula."""
    return tuple(
        math.floor(deg / 360.0 * cpr + 0.5) % cpr
        for deg, cpr in zip(pose_deg, counts_per_rev, strict=True)
    )


def q_deg_of(counts: tuple[int, ...], counts_per_rev: tuple[int, ...]) -> np.ndarray:
    """SPEC.md section 7 SAMPLE: q = counts * 360 / counts_per_rev, wrapped to (-180, 180]."""
    q = np.asarray(counts, dtype=float) * 360.0 / np.asarray(counts_per_rev, dtype=float)
    return np.where(q > 180.0, q - 360.0, q)


@dataclass(frozen=True)
class DeviceConfig:
    """What the device is told on its command line, hence what the host must observe."""

    counts_per_rev: tuple[int, ...] = COUNTS_PER_REV
    counts: tuple[int, ...] = counts_for(POSE_DEG, COUNTS_PER_REV)
    clock_hz: int = 2_000_000
    max_rate_hz: int = 1000
    serial: str = "CONF-ARM-0042"
    boot_id: int = 0x5EC0_1D01
    firmware: tuple[int, int, int] = (3, 14, 15)
    probe_ms: int = 0
    probe_count: int = 0
    ring: int = 256
    uptime_s: float = 0.0
    fault: int = 0
    lifetime_s: float = 60.0
    lose_every: int = 0
    prio_room: int = 1024
    events_issued: int = 0
    pose_deg: tuple[float, ...] | None = None

    def argv(self) -> list[str]:
        def join(values: tuple[object, ...]) -> str:
            return ",".join(str(v) for v in values)

        pose = ["--deg", join(self.pose_deg)] if self.pose_deg else ["--counts", join(self.counts)]
        return [
            *pose,
            *("--cpr", join(self.counts_per_rev), "--clock-hz", str(self.clock_hz)),
            *("--max-rate", str(self.max_rate_hz), "--serial", self.serial),
            *("--boot-id", str(self.boot_id), "--fw", join(self.firmware)),
            *("--probe-ms", str(self.probe_ms), "--probe-count", str(self.probe_count)),
            *("--ring", str(self.ring), "--uptime-s", repr(self.uptime_s)),
            *("--fault", str(self.fault), "--lifetime-s", repr(self.lifetime_s)),
            *("--lose-every", str(self.lose_every), "--prio-room", str(self.prio_room)),
            *("--events-issued", str(self.events_issued)),
        ]

    @property
    def q_deg(self) -> np.ndarray:
        return q_deg_of(self.counts, self.counts_per_rev)


def build_device(out_dir: Path) -> Path:
    """Compile with warnings as errors: the device must be plain, portable C99."""
    gcc = shutil.which("gcc")
    if gcc is None:
        raise FileNotFoundError("gcc is not installed")
    binary = out_dir / "spec_device"
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wconversion", "-pedantic", "-Werror"]
    subprocess.run([gcc, *flags, "-o", str(binary), str(SOURCE)], check=True, timeout=60)
    return binary


@dataclass
class SpecDevice:
    """One running device process; ``stop()`` returns its own receive counters."""

    binary: Path
    config: DeviceConfig
    process: subprocess.Popen[str] = field(init=False)
    path: str = field(init=False)

    def __post_init__(self) -> None:
        self.process = subprocess.Popen(
            [str(self.binary), *self.config.argv()],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            text=True,
        )
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        if not line.startswith("PTY "):
            self.process.kill()
            raise RuntimeError(f"spec_device did not announce its pty: {line!r}")
        self.path = line.split(maxsplit=1)[1].strip()
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._output: list[str] = []
        self._reader = threading.Thread(target=self._read_output, daemon=True)
        self._reader.start()

    def _read_output(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self._lines.put(line)
        self._lines.put(None)

    def wait_note(self, what: str, timeout_s: float = 30.0) -> None:
        """Block until the device announces ``NOTE what`` (a moment of its own timeline)."""
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                line = self._lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise AssertionError(f"the device never said {what!r}") from None
            if line is None:
                raise AssertionError(f"the device exited before saying {what!r}")
            self._output.append(line)
            if line.strip() == f"NOTE {what}":
                return

    def pause(self) -> None:
        """Freeze the firmware (a hung arm): the host sees silence, then a late burst."""
        self.process.send_signal(signal.SIGSTOP)

    def resume(self) -> None:
        self.process.send_signal(signal.SIGCONT)

    def stop(self) -> dict[str, int]:
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGCONT)
            self.process.terminate()
        self.process.wait(timeout=5)
        self._reader.join(5)
        while (line := self._lines.get_nowait() if not self._lines.empty() else None) is not None:
            self._output.append(line)
        match = re.search(r"^STATS (.*)$", "".join(self._output), re.MULTILINE)
        if match is None:
            return {}
        return {k: int(v) for k, v in (item.split("=") for item in match.group(1).split())}


class BareHost:
    """A host with nothing but pyserial and the codec: it chooses every SEQ and sees every frame."""

    def __init__(self, path: str) -> None:
        self.port = serial.Serial(path, timeout=0.01)
        self.decoder = StreamDecoder()
        self.seq = 0
        self._backlog: list[Frame] = []

    def close(self) -> None:
        self.port.close()

    def send(self, message: HostMessage) -> int:
        """One frame with the next SEQ; returns that SEQ."""
        seq = self.seq
        self.port.write(encode(message, seq))
        self.seq = (seq + 1) % 256
        return seq

    def send_raw(self, data: bytes) -> None:
        self.port.write(data)

    def read_until(self, done: Callable[[list[Frame]], bool], timeout_s: float) -> list[Frame]:
        """Frames received until ``done(frames so far)`` or the timeout, whichever first.

        A read can bring frames beyond the one that satisfies ``done``: they are kept for the
        next call, so every frame is seen exactly once and in wire order.
        """
        frames: list[Frame] = []
        deadline = time.monotonic() + timeout_s
        while True:
            while self._backlog:
                frames.append(self._backlog.pop(0))
                if done(frames):
                    return frames
            if time.monotonic() >= deadline:
                return frames
            self._backlog = self.decoder.feed(self.port.read(4096))

    def read_for(self, seconds: float) -> list[Frame]:
        return self.read_until(lambda _: False, seconds)

    def command(self, message: HostMessage, timeout_s: float = 1.0) -> list[Frame]:
        """Send once; frames up to and including the ACK/NAK answering this SEQ."""
        seq = self.send(message)
        return self.read_until(lambda frames: answers(frames, seq), timeout_s)


def answers(frames: list[Frame], seq: int) -> bool:
    """Whether the last frame is the ACK or NAK of the command sent with ``seq``."""
    return bool(frames) and is_answer(frames[-1], seq)


def is_answer(frame: Frame, seq: int) -> bool:
    return isinstance(frame.message, Ack | Nak) and frame.message.acked_seq == seq


def of_type(frames: list[Frame], kind: type) -> list[Frame]:
    return [f for f in frames if isinstance(f.message, kind)]


def frame_of(seq: int, type_: int, payload: bytes) -> bytes:
    """A CRC-valid frame the codec refuses to build (unknown TYPE or wrong LEN)."""
    body = bytes([len(payload), seq, type_]) + payload
    return b"\xa5" + body + crc16(body).to_bytes(2, "little")


def crc16(data: bytes) -> int:
    """SPEC.md section 4, written out here so the test does not trust the codec's CRC."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


class Collector:
    """Subscriber and trigger sink in one: keeps every batch and every stored trigger."""

    def __init__(self) -> None:
        self.pipeline = PointPipeline(trigger_sink=self.store)
        self.subscription = self.pipeline.subscribe()
        self.stored: list[TriggerEvent] = []
        self.batches: list[PointBatch] = []
        self._lock = threading.Lock()

    def store(self, event: TriggerEvent) -> None:
        with self._lock:
            self.stored.append(event)

    def collect(self) -> None:
        self.batches += [b for b in self.subscription.drain() if isinstance(b, PointBatch)]

    def points(self) -> int:
        self.collect()
        return sum(len(b) for b in self.batches)

    def column(self, name: str) -> np.ndarray:
        return np.concatenate([getattr(b, name) for b in self.batches])


def wait_for(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    poll(condition, timeout_s, what)


def start_link(
    device: SpecDevice, collector: Collector, timing: LinkTiming, **options: Any
) -> ArmLink:
    """The daemon's driver on the device's pty, already streaming."""
    link = ArmLink(device.path, collector.pipeline, timing=timing, **options)
    link.start()
    assert link.wait_connected(5.0), f"the driver never streamed: {link.stats().last_error}"
    return link
