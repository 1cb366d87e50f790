"""Connection floods: silent connections are closed, idle ones make room for new clients, busy
ones are never dropped, and the limit holds (a real daemon, real sockets)."""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import Iterator

import httpx
import pytest
import websockets
from api_helpers import RunningDaemon, clean_environment, running_daemon, wait_until

from aacmm_daemon.api.connections import ConnectionGate, descriptor_budget

PER_CLIENT = 8
WAIT_S = 30.0


@pytest.fixture(scope="module")
def limited(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningDaemon]:
    with pytest.MonkeyPatch.context() as patch:
        clean_environment(patch)
        patch.setenv("AACMM_MAX_CONNECTIONS", "12")
        patch.setenv("AACMM_MAX_CONNECTIONS_PER_CLIENT", str(PER_CLIENT))
        patch.setenv("AACMM_HEADER_TIMEOUT_S", "2")
        with running_daemon(tmp_path_factory.mktemp("limited"), "--emulator") as running:
            yield running


def _gate(daemon: RunningDaemon) -> ConnectionGate:
    gate = daemon.context.connections
    assert gate is not None
    return gate


def _closed_by_peer(sock: socket.socket) -> bool:
    """Blocks until the daemon closes `sock` (or WAIT_S passes): True if it did."""
    sock.settimeout(WAIT_S)
    try:
        return sock.recv(1) == b""
    except ConnectionResetError:
        return True
    except TimeoutError:
        return False


def test_a_connection_that_never_sends_a_request_is_closed(limited: RunningDaemon) -> None:
    before = _gate(limited).stats()["header_timeouts"]
    with socket.create_connection(("127.0.0.1", limited.daemon.port)) as silent:
        assert _closed_by_peer(silent)
    with socket.create_connection(("127.0.0.1", limited.daemon.port)) as slow:
        slow.sendall(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # never ends the head
        assert _closed_by_peer(slow)
    assert _gate(limited).stats()["header_timeouts"] >= before + 2


def test_a_flood_of_idle_connections_leaves_room_for_healthz(limited: RunningDaemon) -> None:
    address = ("127.0.0.1", limited.daemon.port)
    with contextlib.ExitStack() as stack:
        flood = [stack.enter_context(socket.create_connection(address)) for _ in range(40)]
        with limited.client() as client:
            for _ in range(5):
                assert client.get("/healthz").status_code == 200
        assert _gate(limited).stats()["open_connections"] <= PER_CLIENT
        assert sum(_closed_by_peer(sock) for sock in flood[:30]) == 30
    assert _gate(limited).stats()["evicted_connections"] >= 30


def test_busy_streams_are_kept_and_a_connection_over_the_limit_is_refused(
    limited: RunningDaemon,
) -> None:
    gate = _gate(limited)
    url = f"{limited.ws_url}/v1/points/stream?rate_hz=1"

    async def scenario() -> None:
        async with contextlib.AsyncExitStack() as stack:
            streams = [
                await stack.enter_async_context(websockets.connect(url, open_timeout=WAIT_S))
                for _ in range(PER_CLIENT)
            ]
            refused = gate.stats()["refused_connections"]
            async with httpx.AsyncClient(base_url=limited.base_url, timeout=WAIT_S) as client:
                with pytest.raises(httpx.TransportError):
                    await client.get("/healthz")
            assert gate.stats()["refused_connections"] == refused + 1
            for ws in streams:
                await asyncio.wait_for(ws.recv(), WAIT_S)

    asyncio.run(scenario())
    wait_until(lambda: gate.stats()["open_connections"] == 0, WAIT_S)
    with limited.client() as client:
        assert client.get("/healthz").status_code == 200
        metrics = client.get("/metrics").text
    assert "aacmm_http_refused_connections" in metrics


def test_a_stream_outlives_the_header_timeout(limited: RunningDaemon) -> None:
    url = f"{limited.ws_url}/v1/points/stream?rate_hz=20"

    async def scenario() -> int:
        async with websockets.connect(url, open_timeout=WAIT_S) as ws:
            loop = asyncio.get_running_loop()
            until = loop.time() + 3.0  # beyond the fixture's 2 s header timeout
            received = 0
            while loop.time() < until:
                await asyncio.wait_for(ws.recv(), WAIT_S)
                received += 1
            return received

    assert asyncio.run(scenario()) > 0


def test_the_limit_fits_under_the_descriptor_limit() -> None:
    import resource

    soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    budget = descriptor_budget(10**9)
    assert budget <= resource.getrlimit(resource.RLIMIT_NOFILE)[0] - 64
    assert budget >= soft - 64
    assert descriptor_budget(100) == 100
