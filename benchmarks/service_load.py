"""The arm comes first under load: a real `aacmm-daemon serve --emulator` process, loopback only.

Run: ``python benchmarks/service_load.py`` (about a minute; ``--seconds`` sets each phase).
Every figure is printed beside the baseline measured in the same run, on the same daemon:

1. idle: trigger latch -> WebSocket latency p50/p99 and captures per second, nothing else
   running;
2. loaded: the same while 200 clients poll GET /v1/points/latest back to back and 20
   WebSocket clients stream; the bars are p99 <= 2x idle and captures/s >= 0.5x idle;
3. flood: 1,100 idle TCP connections (more than the daemon's 1,024 connection limit under
   LimitNOFILE=4096): the slowest /healthz answer (bar: < 1 s) and the triggers that kept
   reaching a WebSocket client.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import multiprocessing
import resource
import socket
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import websockets

sys.path.insert(0, str(Path(__file__).resolve().parent))

from daemon_process import daemon

POLLERS = 200
STREAMERS = 20
IDLE_CONNECTIONS = 1100
TRIGGER_EVERY_S = 0.1
NOFILE = 4096


async def _poller(host: str, port: int, stop: asyncio.Event, counts: list[int]) -> None:
    """GET /v1/points/latest back to back on one keep-alive connection (reconnects)."""
    request = f"GET /v1/points/latest HTTP/1.1\r\nHost: {host}:{port}\r\n\r\n".encode()
    while not stop.is_set():
        try:
            reader, writer = await asyncio.open_connection(host, port)
        except OSError:
            await asyncio.sleep(0.05)
            continue
        try:
            while not stop.is_set():
                writer.write(request)
                head = await reader.readuntil(b"\r\n\r\n")
                length = int(head.split(b"content-length: ", 1)[1].split(b"\r\n", 1)[0])
                await reader.readexactly(length)
                counts[0] += 1
        except (OSError, asyncio.IncompleteReadError, IndexError, ValueError):
            pass
        finally:
            writer.close()


async def _streamer(uri: str, stop: asyncio.Event) -> None:
    with contextlib.suppress(OSError, websockets.WebSocketException):
        async with websockets.connect(uri, max_queue=None) as ws:
            while not stop.is_set():
                await ws.recv()


async def _triggers(base: str, seconds: float) -> tuple[list[float], int]:
    """Latch -> WebSocket latencies (ms) of triggers fired every TRIGGER_EVERY_S, and how many
    were fired."""
    uri = base.replace("http", "ws") + "/v1/points/stream?rate_hz=1"
    latencies: list[float] = []
    fired = 0
    async with (
        websockets.connect(uri, max_queue=None) as ws,
        httpx.AsyncClient(base_url=base, timeout=30) as http,
    ):

        async def fire() -> None:
            nonlocal fired
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                fired += (await http.post("/v1/emulator/trigger")).status_code == 200
                await asyncio.sleep(TRIGGER_EVERY_S)

        async def listen() -> None:
            while True:
                message = json.loads(await ws.recv())
                if message["type"] == "trigger":
                    latencies.append((time.time() - message["host_time"]) * 1e3)

        listener = asyncio.create_task(listen())
        await fire()
        await asyncio.sleep(1.0)  # the last triggers' delivery
        listener.cancel()
    return latencies, fired


async def _captures(base: str, seconds: float) -> float:
    """Captures per second, one client capturing back to back into an open session."""
    async with httpx.AsyncClient(base_url=base, timeout=30) as http:
        session = (await http.post("/v1/sessions", json={"name": "load"})).json()["id"]
        done, started = 0, time.perf_counter()
        while time.perf_counter() - started < seconds:
            response = await http.post(f"/v1/sessions/{session}/points")
            done += response.status_code == 201
        elapsed = time.perf_counter() - started
        await http.post(f"/v1/sessions/{session}/close")
    return done / elapsed


async def _measure(base: str, seconds: float) -> tuple[list[float], float]:
    (latencies, _), rate = await asyncio.gather(_triggers(base, seconds), _captures(base, seconds))
    return latencies, rate


async def _load(base: str, seconds: float) -> int:
    """The polling and streaming clients for `seconds`; how many polls they made."""
    port = int(base.rsplit(":", 1)[1])
    stop, counts = asyncio.Event(), [0]
    uri = base.replace("http", "ws") + "/v1/points/stream"
    load = [asyncio.create_task(_poller("127.0.0.1", port, stop, counts)) for _ in range(POLLERS)]
    load += [asyncio.create_task(_streamer(uri, stop)) for _ in range(STREAMERS)]
    await asyncio.sleep(seconds)
    stop.set()
    for task in load:
        task.cancel()
    await asyncio.gather(*load, return_exceptions=True)
    return counts[0]


def _load_process(base: str, seconds: float, polls: Any) -> None:
    polls.value = asyncio.run(_load(base, seconds))


def _loaded(base: str, seconds: float) -> tuple[list[float], float, float]:
    """The measurement while the load runs in a process of its own (so the measuring clients
    do not compete with the load's for this process's CPU)."""
    polls = multiprocessing.Value("q", 0)
    load = multiprocessing.Process(target=_load_process, args=(base, seconds + 3.0, polls))
    load.start()
    time.sleep(1.5)
    latencies, rate = asyncio.run(_measure(base, seconds))
    load.join()
    return latencies, rate, polls.value / (seconds + 3.0)


async def _flood(base: str, seconds: float) -> tuple[float, int, int, int]:
    """(slowest /healthz in s, triggers delivered and fired, idle sockets the daemon closed)."""
    port = int(base.rsplit(":", 1)[1])
    idle: list[socket.socket] = []
    for _ in range(IDLE_CONNECTIONS):
        sock = socket.socket()
        sock.setblocking(False)
        with contextlib.suppress(BlockingIOError):
            sock.connect(("127.0.0.1", port))
        idle.append(sock)
    slowest = 0.0
    triggers = asyncio.create_task(_triggers(base, seconds))
    await asyncio.sleep(0)
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        started = time.perf_counter()
        async with httpx.AsyncClient(base_url=base, timeout=10) as http:
            try:
                ok = (await http.get("/healthz")).status_code == 200
            except httpx.TransportError:
                ok = False
        slowest = max(slowest, time.perf_counter() - started if ok else float("inf"))
        await asyncio.sleep(0.1)
    latencies, fired = await triggers
    closed = 0
    for sock in idle:
        try:
            closed += sock.recv(1) == b""
        except (BlockingIOError, OSError) as exc:
            closed += not isinstance(exc, BlockingIOError)
        sock.close()
    return slowest, len(latencies), fired, closed


def _loop_throughput(seconds: float) -> None:
    """GET /v1/points/latest per second with the read budget off, asyncio's loop against
    uvloop (httptools parses HTTP in both)."""
    rates = {}
    for name, uvloop in (("asyncio", "false"), ("uvloop", "true")):
        settings = {"AACMM_UVLOOP": uvloop, "AACMM_READ_RATE_LIMIT_HZ": "0"}
        with (
            tempfile.TemporaryDirectory() as scratch,
            daemon(1000, Path(scratch), settings) as (base, _),
        ):
            rates[name] = asyncio.run(_load(base, seconds)) / seconds
    print(
        f"GET /v1/points/latest, {POLLERS} pollers, no read budget: asyncio "
        f"{rates['asyncio']:.0f}/s, uvloop {rates['uvloop']:.0f}/s: "
        f"ratio {rates['uvloop'] / rates['asyncio']:.2f}"
    )


def _p(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="length of each phase")
    parser.add_argument(
        "--loops", action="store_true", help="only compare asyncio's loop with uvloop"
    )
    parser.add_argument(
        "--read-limit-hz",
        default=None,
        help="the daemon's read_rate_limit_hz (0: no read budget, to see what it buys)",
    )
    args = parser.parse_args()
    _, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))  # the clients' own sockets
    if args.loops:
        _loop_throughput(args.seconds)
        return 0
    settings = {}
    if args.read_limit_hz is not None:
        settings["AACMM_READ_RATE_LIMIT_HZ"] = str(args.read_limit_hz)
    with (
        tempfile.TemporaryDirectory() as scratch,
        daemon(1000, Path(scratch), settings, nofile=NOFILE) as (base, _),
    ):
        idle_latencies, idle_rate = asyncio.run(_measure(base, args.seconds))
        loaded_latencies, loaded_rate, polls = _loaded(base, args.seconds)
        slowest, delivered, fired, closed = asyncio.run(_flood(base, args.seconds))
        metrics = httpx.get(base + "/metrics").text
    idle_p99, loaded_p99 = _p(idle_latencies, 99), _p(loaded_latencies, 99)
    print(
        f"trigger latch -> WebSocket, idle:   p50 {_p(idle_latencies, 50):7.1f} ms  "
        f"p99 {idle_p99:7.1f} ms  ({len(idle_latencies)} triggers)"
    )
    print(
        f"trigger latch -> WebSocket, loaded: p50 {_p(loaded_latencies, 50):7.1f} ms  "
        f"p99 {loaded_p99:7.1f} ms  ({len(loaded_latencies)} triggers; "
        f"{POLLERS} pollers at {polls:.0f} GET/s, {STREAMERS} WebSocket clients)"
    )
    print(f"  p99 ratio loaded/idle: {loaded_p99 / idle_p99:.2f}  (bar <= 2)")
    print(
        f"captures/s idle {idle_rate:.1f}, loaded {loaded_rate:.1f}: "
        f"ratio {loaded_rate / idle_rate:.2f}  (bar >= 0.5)"
    )
    print(
        f"{IDLE_CONNECTIONS} idle connections: slowest /healthz {slowest * 1e3:.0f} ms "
        f"(bar < 1000), triggers delivered {delivered} of {fired} fired, "
        f"idle sockets closed {closed}"
    )
    for line in metrics.splitlines():
        if line.startswith("aacmm_http_") and not line.startswith("#"):
            print(" ", line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
