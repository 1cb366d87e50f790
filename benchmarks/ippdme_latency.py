"""Probe trigger -> I++ DME manual-hit event latency, beside trigger -> WebSocket message.

Run: ``python benchmarks/ippdme_latency.py`` (``--quick`` for fewer triggers). The daemon
runs in its own process (``serve --emulator``, its I++ DME server on a free port); one I++
client (StartSession, EnableUser, OnPtMeasReport(X(), Y(), Z(), IJK(), R())) and one WebSocket
client listen at the same time, and every trigger's latency is measured on both from the
instant the arm latched it (the event's host_time, the same clock as this process). The
WebSocket path is the baseline: the ratio says what the I++ path adds.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import re
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import numpy as np
import websockets
from daemon_process import daemon

IPPDME = re.compile(r"I\+\+ DME server listening on 127\.0\.0\.1:(\d+)")


@contextmanager
def ippdme_daemon(workdir: Path) -> Iterator[tuple[str, int]]:
    """(HTTP base URL, I++ port) of a daemon process (daemon_process.py) with its I++ DME
    server on a free port."""
    with daemon(1000, workdir, settings={"AACMM_IPPDME_PORT": "0"}) as (base, _):
        log, deadline = workdir / "daemon.log", time.monotonic() + 60
        while not (found := IPPDME.search(log.read_text())):
            if time.monotonic() > deadline:
                raise SystemExit(f"the I++ DME server did not start:\n{log.read_text()}")
            time.sleep(0.05)
        yield base, int(found.group(1))


async def ipp_transaction(
    reader: asyncio.StreamReader, writer: asyncio.StreamWriter, line: str
) -> None:
    writer.write(line.encode("ascii") + b"\r\n")
    tag = line[:5]
    while (await reader.readuntil(b"\r\n")).decode().strip() != f"{tag} %":
        pass


async def next_hit(reader: asyncio.StreamReader) -> float:
    while not (await reader.readuntil(b"\r\n")).startswith(b"E0000 # PtMeas("):
        pass
    return time.time()


async def next_trigger(ws: websockets.ClientConnection) -> tuple[float, dict[str, object]]:
    while True:
        message = json.loads(await ws.recv())
        if message["type"] == "trigger":
            return time.time(), message


async def measure(base: str, port: int, count: int) -> tuple[list[float], list[float]]:
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    for line in (
        "00001 StartSession()",
        "00002 EnableUser()",
        "00003 OnPtMeasReport(X(), Y(), Z(), IJK(), R())",
    ):
        await ipp_transaction(reader, writer, line)
    ipp_ms, ws_ms = [], []
    uri = base.replace("http", "ws") + "/v1/points/stream?rate_hz=1"
    async with websockets.connect(uri) as ws, httpx.AsyncClient(base_url=base) as http:
        for _ in range(count):
            hit = asyncio.create_task(next_hit(reader))
            streamed = asyncio.create_task(next_trigger(ws))
            (await http.post("/v1/emulator/trigger")).raise_for_status()
            ws_at, message = await streamed
            ipp_at = await hit
            latched = float(message["host_time"])  # type: ignore[arg-type]
            ipp_ms.append((ipp_at - latched) * 1e3)
            ws_ms.append((ws_at - latched) * 1e3)
            await asyncio.sleep(0.01)
    writer.close()
    return ipp_ms, ws_ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="50 triggers instead of 300")
    count = 50 if parser.parse_args().quick else 300
    with (
        tempfile.TemporaryDirectory(prefix="aacmm-bench-") as scratch,
        ippdme_daemon(Path(scratch)) as (
            base,
            port,
        ),
    ):
        ipp_ms, ws_ms = asyncio.run(measure(base, port, count))
    ipp50, ipp99 = np.percentile(ipp_ms, [50, 99])
    ws50, ws99 = np.percentile(ws_ms, [50, 99])
    print(f"trigger latch -> client, {count} triggers, ms (p50 / p99):")
    print(f"  WebSocket (baseline)   {ws50:7.2f} / {ws99:7.2f}")
    print(f"  I++ DME manual hit     {ipp50:7.2f} / {ipp99:7.2f}")
    print(f"  ratio I++ / WebSocket  {ipp50 / ws50:7.2f} / {ipp99 / ws99:7.2f}")


if __name__ == "__main__":
    main()
