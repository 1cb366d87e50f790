"""Driver pipeline figures: throughput, CPU at 1 kHz, trigger latency, clock-sync error.

Run: ``python benchmarks/driver_pipeline.py`` (about a minute; ``--quick`` for a shorter run).
Every figure is printed next to a baseline measured in the same process:
- throughput of the batched path (HostProtocol.data_received, what the reader thread runs) against
  the per-frame incremental path (decode frame by frame, one Point per frame);
- reader-thread CPU at a 1 kHz emulator stream against a bare pty read loop, with reads decoded
  in batches paced by LinkTiming.pace_s (the default) and each at once;
- trigger -> subscriber latency with an in-memory sink and with a SQLite sink.
The clock-sync figures are benchmarks/clock_sync.py's.
"""

from __future__ import annotations

import argparse
import sqlite3
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import serial

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from aacmm_daemon.driver import (
    ActiveModel,
    ArmLink,
    CompensationModel,
    Compensator,
    EventLedger,
    HostProtocol,
    LinkTiming,
    PointPipeline,
    TriggerEvent,
)
from aacmm_daemon.driver.effects import PointsReady
from aacmm_daemon.driver.statistics import Counters
from aacmm_daemon.emulator import EmulatedArm, PtyEmulator
from aacmm_daemon.kinematics import paper_truth
from firmware_protocol import (
    SAMPLE_RECORD,
    IdentifyReply,
    Sample,
    StartStream,
    Status,
    StreamDecoder,
    encode,
    encode_samples,
)

CPR = 1 << 24
IDENTITY = IdentifyReply(1, 0, (1, 0, 0), 1000, 1_000_000, 1, "BENCH", (CPR,) * 6)


def encoded_stream(frames: int, seed: int = 0) -> bytes:
    """A 1 kHz stream as the arm sends it: SAMPLE frames and one STATUS per second."""
    arm = EmulatedArm(seed=seed)
    ticks = np.arange(frames, dtype=np.int64) * 1000
    q = arm.q_deg_at(0.0) + np.cumsum(np.random.default_rng(seed).normal(0, 0.01, (frames, 6)), 0)
    records = np.zeros(frames, dtype=SAMPLE_RECORD)
    records["time"] = ticks & 0xFFFFFFFF
    records["counts"] = arm.counts_for(q)
    parts, seq = [], 0
    for start in range(0, frames, 1000):
        block = records[start : start + 1000].copy()
        block["seq"] = (seq + np.arange(len(block))) & 0xFF
        seq = (seq + len(block)) & 0xFF
        parts.append(encode_samples(block))
        parts.append(encode(Status(1, 0, 0, 0), seq))
        seq = (seq + 1) & 0xFF
    return b"".join(parts)


def chunks(data: bytes, size: int) -> list[bytes]:
    return [data[i : i + size] for i in range(0, len(data), size)]


def new_protocol() -> HostProtocol:
    """A protocol core past its handshake, as the reader thread holds it while streaming."""
    protocol = HostProtocol(CompensationModel(paper_truth(), 1), EventLedger(), Counters())
    protocol.identity = IDENTITY
    protocol.adopt()
    protocol.measurement.clock_sync.add(0.0, 50e-6, 0)
    protocol.stream.device_streaming = True  # reads are paced (LinkTiming.pace_s)
    return protocol


def batched_rate(stream: list[bytes], frames: int) -> tuple[float, float]:
    """Frames per second through HostProtocol.data_received (exactly what the reader thread
    runs), its points published, a subscriber drained after every read."""
    pipeline = PointPipeline()
    sub = pipeline.subscribe(max_points=1 << 20)
    protocol = new_protocol()
    received = 0
    # The last reads are held until the pace interval has passed: the timer decodes them.
    calls = [lambda chunk=chunk: protocol.data_received(chunk, 1.0) for chunk in stream]
    calls.append(lambda: protocol.timer(1.0 + protocol.timing.pace_s))
    t0, c0 = time.perf_counter(), time.thread_time()
    for call in calls:
        for effect in call():
            if type(effect) is PointsReady:
                pipeline.publish_points(effect.batch)
        for item in sub.drain():
            received += len(item)
    wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
    stats = protocol.stream.decoder.stats
    lost = frames - protocol.counters.points_computed
    assert lost == 0 and received == frames and stats.sequence_gaps == 0, "frames were lost"
    return frames / wall, frames / cpu


def incremental_rate(stream: list[bytes], frames: int) -> float:
    """The baseline: frame-by-frame decode, one scalar point and one Point object per frame."""
    decoder = StreamDecoder()
    compensator = Compensator(IDENTITY.counts_per_rev)
    active = ActiveModel.build(1, paper_truth())
    points = 0
    t0 = time.perf_counter()
    for chunk in stream:
        for frame in decoder.feed(chunk):
            message = frame.message
            if isinstance(message, Sample):
                compensator.point(frame.seq, message.time, 0.0, message.counts, 0, active)
                points += 1
    elapsed = time.perf_counter() - t0
    assert points == frames
    return frames / elapsed


def throughput(frames: int) -> None:
    print(f"\n== decode + compensation + publish, one core ({frames:,} SAMPLE frames) ==")
    data = encoded_stream(frames)
    base_frames = min(frames, 50_000)
    base_data = encoded_stream(base_frames)
    baseline = incremental_rate(chunks(base_data, 4096), base_frames)
    print(f"baseline per-frame incremental path (4096 B reads): {baseline:>12,.0f} frames/s")
    for size in (512, 4096, 16384, 65536):
        wall_rate, cpu_rate = batched_rate(chunks(data, size), frames)
        print(
            f"batched protocol core, {size:>6} B reads: {wall_rate:>12,.0f} frames/s "
            f"({cpu_rate:,.0f}/s of thread CPU)  x{wall_rate / baseline:.1f} vs baseline, "
            "zero loss"
        )


def crossover() -> None:
    print("\n== scalar vs numpy compensation for small batches (SCALAR_MAX) ==")
    active = ActiveModel.build(1, paper_truth())
    rng = np.random.default_rng(1)
    scalar, vector = Compensator((CPR,) * 6, 10**9), Compensator((CPR,) * 6, 0)
    row = []
    for n in (1, 2, 4, 8, 12, 16, 24, 32):
        rec = np.zeros(n, dtype=SAMPLE_RECORD)
        rec["counts"] = rng.integers(0, CPR, (n, 6))
        t, h = np.arange(n, dtype=np.int64), np.zeros(n)
        times = []
        for compensator in (scalar, vector):
            start, repeat = time.perf_counter(), 2000
            for _ in range(repeat):
                compensator.batch(rec, t, h, active)
            times.append((time.perf_counter() - start) / repeat * 1e6)
        row.append(f"n={n}: {times[0]:.1f}/{times[1]:.1f} us (x{times[1] / times[0]:.2f})")
    print("scalar/numpy per batch: " + ", ".join(row))


def run_link(seconds: float, pace_s: float, faults_seed: int = 0) -> tuple[float, int]:
    """Reader-thread CPU share (percent of one core) while streaming at 1 kHz, decoding reads
    in batches paced by ``pace_s``."""
    arm = EmulatedArm(seed=faults_seed)
    arm.follow_trajectory()
    with PtyEmulator(arm) as port:
        pipeline = PointPipeline()
        sub = pipeline.subscribe(max_points=100_000)
        model = CompensationModel(paper_truth(), 1)
        link = ArmLink(port.path, pipeline, model=model, timing=LinkTiming(pace_s=pace_s))
        link.start()
        assert link.wait_connected(5.0), link.last_error
        time.sleep(1.0)
        clock = time.pthread_getcpuclockid(link.reader_thread.ident)
        c0, t0, p0 = time.clock_gettime(clock), time.monotonic(), link.stats().points_computed
        deadline = t0 + seconds
        while time.monotonic() < deadline:
            time.sleep(0.05)
            sub.drain()
        cpu, wall = time.clock_gettime(clock) - c0, time.monotonic() - t0
        points = link.stats().points_computed - p0
        link.stop()
    return 100.0 * cpu / wall, int(points / wall)


def bare_read_loop(seconds: float) -> float:
    """The floor: a thread that only reads the same 1 kHz stream off the pty (whatever is there
    at each wake-up) and does nothing with it; percent of one core."""
    arm = EmulatedArm(seed=0)
    arm.follow_trajectory()
    with PtyEmulator(arm) as port:
        tty = serial.Serial(port.path, timeout=0.02)
        tty.write(encode(StartStream(1000), 0))
        done = threading.Event()
        used: list[float] = []

        def read() -> None:
            c0, t0 = time.thread_time(), time.monotonic()
            while not done.is_set():
                tty.read(max(1, tty.in_waiting))
            used.append(100.0 * (time.thread_time() - c0) / (time.monotonic() - t0))

        reader = threading.Thread(target=read)
        reader.start()
        done.wait(seconds)
        done.set()
        reader.join()
        tty.close()
    return used[0]


def cpu_at_1khz(seconds: float) -> None:
    print(f"\n== daemon-side CPU at a 1 kHz emulator stream ({seconds:.0f} s, reader thread) ==")
    bare = bare_read_loop(seconds / 2)
    paced, rate = run_link(seconds, LinkTiming().pace_s)
    unpaced, _ = run_link(seconds / 2, 0.0)
    print(f"bare pty read loop (floor):  {bare:.2f} % of one core")
    print(
        f"a read per frame, batches paced {LinkTiming().pace_s * 1e3:.0f} ms (defaults): "
        f"{paced:.2f} % of one core at {rate} points/s "
        f"(x{paced / bare:.2f} the bare loop)"
    )
    print(f"every read decoded at once:  {unpaced:.2f} % of one core  (x{unpaced / bare:.2f})")


def sqlite_sink(path: Path):
    db = sqlite3.connect(path, check_same_thread=False)
    db.execute("PRAGMA journal_mode=WAL")
    db.execute("PRAGMA synchronous=FULL")
    db.execute("CREATE TABLE triggers (boot INTEGER, id INTEGER, x REAL, y REAL, z REAL)")

    def sink(event: TriggerEvent) -> None:
        p = event.point
        with db:
            db.execute(
                "INSERT INTO triggers VALUES (?, ?, ?, ?, ?)",
                (event.boot_id, event.event_id, p.x_mm, p.y_mm, p.z_mm),
            )

    return sink


def trigger_latency(count: int, sink_name: str, sink) -> np.ndarray:
    arm = EmulatedArm(seed=3)
    arm.follow_trajectory()
    fired: dict[int, float] = {}
    seen: dict[int, float] = {}
    with PtyEmulator(arm) as port:
        pipeline = PointPipeline(trigger_sink=sink)
        wake = threading.Event()
        sub = pipeline.subscribe(notify=wake.set)
        link = ArmLink(port.path, pipeline)
        link.start()
        assert link.wait_connected(5.0), link.last_error
        stop = threading.Event()

        def consumer() -> None:
            while not stop.is_set():
                if wake.wait(0.1):
                    wake.clear()
                    now = time.monotonic()
                    for item in sub.drain():
                        if isinstance(item, TriggerEvent):
                            seen[item.event_id] = now

        thread = threading.Thread(target=consumer)
        thread.start()
        rng = np.random.default_rng(4)
        for _ in range(count):
            time.sleep(rng.uniform(0.005, 0.02))
            t = time.monotonic()
            fired[arm.trigger()] = t
        deadline = time.monotonic() + 5
        while len(seen) < count and time.monotonic() < deadline:
            time.sleep(0.01)
        stop.set()
        thread.join()
        link.stop()
    assert set(seen) == set(fired), f"{sink_name}: triggers missing"
    return np.array([seen[i] - fired[i] for i in fired]) * 1e3


def latency(count: int) -> None:
    print(f"\n== trigger -> TriggerEvent drained by a subscriber ({count} triggers, 1 kHz) ==")
    memory = trigger_latency(count, "memory", lambda event: None)
    with tempfile.TemporaryDirectory() as tmp:
        stored = trigger_latency(count, "sqlite", sqlite_sink(Path(tmp) / "t.sqlite3"))
    for name, ms in (("in-memory sink", memory), ("SQLite sink (WAL, synchronous=FULL)", stored)):
        p50, p99 = np.percentile(ms, [50, 99])
        print(f"{name:38s} p50 {p50:.2f} ms  p99 {p99:.2f} ms  max {ms.max():.2f} ms")
    ratio = np.percentile(stored, 99) / np.percentile(memory, 99)
    print(f"SQLite sink vs in-memory p99: x{ratio:.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs, rougher figures")
    args = parser.parse_args()
    quick = args.quick
    throughput(200_000 if quick else 1_000_000)
    crossover()
    cpu_at_1khz(4.0 if quick else 10.0)
    latency(100 if quick else 300)


if __name__ == "__main__":
    main()
