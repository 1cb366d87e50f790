"""HTTP API figures against a real `aacmm-daemon serve --emulator` process, over loopback.

Run: ``python benchmarks/api_latency.py`` (about a minute; ``--quick`` for a shorter run).
The daemon runs in its own process (as deployed) and the clients here; every figure is printed
next to a baseline measured in the same run:
- trigger -> WebSocket client latency, p50 / p99, of triggers fired by POST
  /v1/emulator/trigger (`serve --emulator` runs the arm in a process of its own), from the
  instant the arm latched the trigger (the event's host_time) and from the HTTP request that
  fired it, against a plain GET /healthz round trip, and the latch p99 against a bare SQLite
  WAL commit (synchronous=FULL) timed here on the same disk, one after each trigger so that
  both see the same load (the bar: <= 3x that p99 + 2 ms; a trigger is committed before it
  is announced);
- the same latch -> WebSocket latency and bar on a daemon reading an `aacmm-daemon emulate`
  arm it does not control (as a real arm), which fires the probe itself every 50 ms;
- the CPU of the daemon and its emulated arm's process at 1 kHz with one default-rate
  WebSocket client, against a process running the same emulator and only a bare pty read
  loop (the bar: <= 3x);
- live points per second one WebSocket client receives unthrottled (?rate_hz=0), against the
  frame rate the arm produces, at the default 1 kHz and at a 10 kHz emulated arm;
- POST /v1/calibrations latency for 50 and 2,000 points, against calling identify() on the
  same data in this process, and what a stream client in a process of its own receives while
  2,000-point calibrations run back to back (points/s, the longest wait between its messages).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
import websockets

REPO_ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO_ROOT))

from daemon_process import daemon, emulated_arm  # noqa: E402

from aacmm_daemon.kinematics import ParameterSet, identify  # noqa: E402
from aacmm_daemon.kinematics.inverse import joint_spread_deg  # noqa: E402


def percentiles(samples_ms: list[float]) -> tuple[float, float]:
    values = np.asarray(samples_ms)
    return float(np.percentile(values, 50)), float(np.percentile(values, 99))


def healthz_round_trip(base: str, count: int) -> list[float]:
    with httpx.Client(base_url=base) as http:
        http.get("/healthz")
        samples = []
        for _ in range(count):
            started = time.perf_counter()
            http.get("/healthz")
            samples.append((time.perf_counter() - started) * 1e3)
    return samples


async def trigger_latency(
    base: str, count: int, commits: BareCommits
) -> tuple[list[float], list[float]]:
    """(from the latch instant, from the HTTP request) in ms, one trigger at a time, each
    followed by one bare commit, so both see the same load on the machine and its disk."""
    from_latch, from_request = [], []
    uri = base.replace("http", "ws") + "/v1/points/stream?rate_hz=1"
    async with websockets.connect(uri) as ws, httpx.AsyncClient(base_url=base) as http:
        for _ in range(count):
            started = time.perf_counter()
            fire = asyncio.create_task(http.post("/v1/emulator/trigger"))
            while True:
                message = json.loads(await ws.recv())
                if message["type"] == "trigger":
                    break
            received_wall, received = time.time(), time.perf_counter()
            assert message["event_id"] == (await fire).json()["event_id"]
            from_latch.append((received_wall - message["host_time"]) * 1e3)
            from_request.append((received - started) * 1e3)
            commits.once()
            await asyncio.sleep(0.01)
    return from_latch, from_request


async def fired_latency(base: str, count: int, commits: BareCommits) -> list[float]:
    """Latch -> WebSocket in ms of triggers the arm fires itself (no HTTP request to fire
    them), each followed by one bare commit."""
    from_latch = []
    uri = base.replace("http", "ws") + "/v1/points/stream?rate_hz=1"
    async with websockets.connect(uri) as ws:
        while len(from_latch) < count:
            message = json.loads(await ws.recv())
            if message["type"] == "trigger":
                from_latch.append((time.time() - message["host_time"]) * 1e3)
                commits.once()
    return from_latch


async def stream_rate(base: str, seconds: float) -> float:
    """Points per second one unthrottled client receives (a "points" message counting as its
    points)."""
    uri = base.replace("http", "ws") + "/v1/points/stream?rate_hz=0"
    async with websockets.connect(uri, max_queue=None) as ws:
        await ws.recv()
        received, started = 0, time.perf_counter()
        while (elapsed := time.perf_counter() - started) < seconds:
            received += points_in(await ws.recv())
    return received / elapsed


def points_in(message: str | bytes) -> int:
    """How many live points one stream message carries."""
    decoded = json.loads(message)
    return {"point": 1, "points": len(decoded.get("points", ()))}.get(decoded["type"], 0)


class BareCommits:
    """One-row commits to a WAL database with synchronous=FULL, as the store's are, in ms."""

    def __init__(self, directory: Path) -> None:
        self.samples: list[float] = []
        self._db = sqlite3.connect(directory / "bare.sqlite3")
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.execute("CREATE TABLE t (boot INTEGER, id INTEGER, x REAL, y REAL, z REAL)")

    def once(self) -> None:
        started = time.perf_counter()
        with self._db:
            self._db.execute("INSERT INTO t VALUES (?, ?, ?, ?, ?)", (1, 0, 1.0, 2.0, 3.0))
        self.samples.append((time.perf_counter() - started) * 1e3)

    def close(self) -> None:
        self._db.close()


def process_cpu_s(pid: int) -> float:
    """User + system CPU seconds so far of a process and its live child processes (the
    daemon's emulated arm runs in one), from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    own = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    children = [
        int(child)
        for task in Path(f"/proc/{pid}/task").iterdir()
        for child in (task / "children").read_text().split()
    ]
    return own + sum(process_cpu_s(child) for child in children)


async def daemon_cpu_percent(base: str, pid: int, seconds: float) -> float:
    """The daemon's CPU with its emulated arm's (percent of one core) while one default-rate
    client reads the stream."""
    async with websockets.connect(base.replace("http", "ws") + "/v1/points/stream") as ws:
        await ws.recv()
        cpu, started = process_cpu_s(pid), time.monotonic()
        while time.monotonic() - started < seconds:
            await ws.recv()
        return 100.0 * (process_cpu_s(pid) - cpu) / (time.monotonic() - started)


BARE_LOOP = """
import sys, time
sys.path.insert(0, sys.argv[1])
from driver_pipeline import bare_read_loop
cpu, started = time.process_time(), time.monotonic()
bare_read_loop(float(sys.argv[2]))
print(100.0 * (time.process_time() - cpu) / (time.monotonic() - started))
"""


def bare_loop_cpu_percent(seconds: float) -> float:
    """A process that runs the emulated arm at 1 kHz on a pty and only reads it (the floor)."""
    argv = [sys.executable, "-c", BARE_LOOP, str(REPO_ROOT / "benchmarks"), str(seconds)]
    done = subprocess.run(argv, capture_output=True, text=True, check=True, cwd=REPO_ROOT)
    return float(done.stdout.split()[-1])


def arm_rate(base: str) -> float:
    return float(httpx.get(base + "/v1/device").json()["frame_rate_hz"])


def capture_session(http: httpx.Client, poses: np.ndarray) -> int:
    session_id = http.post("/v1/sessions", json={"name": f"{len(poses)} poses"}).json()["id"]
    for q in poses.tolist():
        http.post("/v1/emulator/pose", json={"q_deg": q})
        while True:
            latest = http.get("/v1/points/latest").json()
            if joint_spread_deg(np.asarray(latest["q_deg"]), np.asarray(q)) < 1e-4:
                break
        truth = http.get("/v1/emulator/truth").json()
        reference = [truth["x_mm"], truth["y_mm"], truth["z_mm"]]
        http.post(f"/v1/sessions/{session_id}/points", json={"reference_mm": reference})
    return session_id


def calibration_figures(base: str, counts: list[int], repeats: int) -> None:
    rng = np.random.default_rng(7)
    with httpx.Client(base_url=base, timeout=600) as http:
        nominal = ParameterSet.from_dict(http.get("/v1/parameters/active").json()["parameters"])
        for count in counts:
            session_id = capture_session(http, rng.uniform(-150, 150, size=(count, 6)))
            points = http.get(f"/v1/sessions/{session_id}/points").json()["points"]
            q = np.array([p["q_deg"] for p in points])
            reference = np.array([p["reference_mm"] for p in points])
            # The daemon allows for its arm's encoder steps (robust.py); so does identify() here.
            warm = http.post("/v1/calibrations", json={"session_id": session_id})
            steps = warm.raise_for_status().json()["robust"]["joint_resolution_deg"]
            library, api = [], []
            for _ in range(repeats):
                started = time.perf_counter()
                identify(nominal, q, reference, joint_resolution_deg=steps)
                library.append(time.perf_counter() - started)
                started = time.perf_counter()
                response = http.post("/v1/calibrations", json={"session_id": session_id})
                api.append(time.perf_counter() - started)
                response.raise_for_status()
            api_ms, lib_ms = statistics.median(api) * 1e3, statistics.median(library) * 1e3
            ratio = api_ms / lib_ms
            bar = "" if count != 2000 else f" (bar 1.5x: {'met' if ratio <= 1.5 else 'MISSED'})"
            print(
                f"  calibration, {count:5d} points: POST {api_ms:8.1f} ms median of {repeats}; "
                f"identify() here {lib_ms:8.1f} ms; ratio {ratio:5.2f}{bar}"
            )
            if count == max(counts):
                rate, busy, idle = stream_during_calibrations(http, base, session_id, 3.0)
                print(
                    f"  stream client (a process of its own) while these calibrations run back "
                    f"to back for 3 s: {rate:7.0f} points/s; longest wait between messages "
                    f"{busy:.1f} ms during them, {idle:.1f} ms otherwise"
                )


STREAM_LISTENER = """
import asyncio, json, sys, time
import websockets

async def listen(uri: str, seconds: float) -> None:
    async with websockets.connect(uri, max_queue=None) as ws:
        await ws.recv()
        print("ready", flush=True)
        seen, end = [], time.monotonic() + seconds
        while time.monotonic() < end:
            message = json.loads(await ws.recv())
            count = {"point": 1, "points": len(message.get("points", ()))}.get(message["type"], 0)
            seen.append((time.monotonic(), count))
    print(json.dumps(seen), flush=True)

asyncio.run(listen(sys.argv[1], float(sys.argv[2])))
"""


def stream_during_calibrations(
    http: httpx.Client, base: str, session_id: int, seconds: float
) -> tuple[float, float, float]:
    """A stream client in a process of its own (so that its waits are the daemon's, not this
    process's), while calibrations run back to back for `seconds`: the points/s it receives
    and the longest wait between its messages during them, and otherwise (ms)."""
    uri = base.replace("http", "ws") + "/v1/points/stream?rate_hz=0"
    argv = [sys.executable, "-c", STREAM_LISTENER, uri, str(seconds + 1.0)]
    listener = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
    assert listener.stdout is not None
    if listener.stdout.readline().strip() != "ready":
        raise SystemExit("the stream listener did not start")
    spans: list[tuple[float, float]] = []
    started = time.monotonic()
    while time.monotonic() < started + seconds:
        begun = time.monotonic()
        http.post("/v1/calibrations", json={"session_id": session_id}).raise_for_status()
        spans.append((begun, time.monotonic()))
    seen = np.array(json.loads(listener.stdout.readline()))
    listener.wait()
    times, counts = seen[:, 0], seen[:, 1]
    gaps, ends = np.diff(times), times[1:]
    during = np.zeros(len(gaps), dtype=bool)
    for begun, done in spans:
        during |= (ends > begun) & (ends <= done)
    window = (times > started) & (times <= spans[-1][1])
    rate = float(counts[window].sum()) / (spans[-1][1] - started)
    return rate, float(gaps[during].max()) * 1e3, float(gaps[~during].max()) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples, no 2,000 points")
    options = parser.parse_args()
    triggers = 100 if options.quick else 300
    seconds = 2.0 if options.quick else 5.0
    counts = [50] if options.quick else [50, 2000]
    with tempfile.TemporaryDirectory(prefix="aacmm-bench-") as scratch:
        with daemon(1000, Path(scratch) / "1k") as (base, pid):
            baseline = percentiles(healthz_round_trip(base, triggers))
            commits = BareCommits(Path(scratch))
            latency = asyncio.run(trigger_latency(base, triggers, commits))
            latch, request = (percentiles(s) for s in latency)
            commit = percentiles(commits.samples)
            commits.close()
            print(f"daemon at {base}, emulated arm at 1 kHz ({triggers} triggers)")
            print(
                f"  GET /healthz round trip  p50 {baseline[0]:6.2f} ms  p99 {baseline[1]:6.2f} ms"
            )
            for name, (p50, p99) in (("latch", latch), ("request", request)):
                print(
                    f"  trigger -> WS from {name:7s} p50 {p50:6.2f} ms  p99 {p99:6.2f} ms  "
                    f"(p50 x{p50 / baseline[0]:.1f} healthz)"
                )
            bar = 3 * commit[1] + 2
            print(
                f"  bare SQLite WAL commit (synchronous=FULL, same disk, one after each trigger) "
                f"p50 {commit[0]:6.2f} ms  "
                f"p99 {commit[1]:6.2f} ms; latch p99 x{latch[1] / commit[1]:.2f} of it "
                f"(bar 3x + 2 ms = {bar:.2f} ms: {'met' if latch[1] <= bar else 'MISSED'})"
            )
            received, produced = asyncio.run(stream_rate(base, seconds)), arm_rate(base)
            print(
                f"  one WS client, rate_hz=0: {received:7.0f} points/s of {produced:7.0f} "
                f"produced (ratio {received / produced:.3f})"
            )
            used = asyncio.run(daemon_cpu_percent(base, pid, seconds))
            floor = bare_loop_cpu_percent(seconds)
            print(
                f"  daemon CPU, one default-rate WS client: {used:6.2f} % of one core; "
                f"emulator + bare pty read loop {floor:6.2f} %; ratio {used / floor:.2f} "
                f"(bar 3x: {'met' if used <= 3 * floor else 'MISSED'})"
            )
            calibration_figures(base, counts, 1 if options.quick else 3)
        with (
            emulated_arm(0.05) as pty,
            daemon(1000, Path(scratch) / "arm", serial=pty) as (
                base,
                _,
            ),
        ):
            commits = BareCommits(Path(scratch) / "arm")
            latch = percentiles(asyncio.run(fired_latency(base, triggers, commits)))
            commit = percentiles(commits.samples)
            commits.close()
            bar = 3 * commit[1] + 2
            print(f"an `emulate` arm on --serial, firing every 50 ms ({triggers} triggers)")
            print(
                f"  trigger -> WS from latch   p50 {latch[0]:6.2f} ms  p99 {latch[1]:6.2f} ms; "
                f"bare commit after each p50 {commit[0]:6.2f} ms  p99 {commit[1]:6.2f} ms; "
                f"latch p99 x{latch[1] / commit[1]:.2f} of it (bar 3x + 2 ms = {bar:.2f} ms: "
                f"{'met' if latch[1] <= bar else 'MISSED'})"
            )
        with daemon(10000, Path(scratch) / "10k") as (base, _):
            time.sleep(1.0)
            received, produced = asyncio.run(stream_rate(base, seconds)), arm_rate(base)
            print("emulated arm at 10 kHz")
            print(
                f"  one WS client, rate_hz=0: {received:7.0f} points/s of {produced:7.0f} "
                f"produced (ratio {received / produced:.3f})"
            )


if __name__ == "__main__":
    main()
