"""A browser page is an attacker: foreign Host names (DNS rebinding) get 421, foreign Origins
(CSRF, cross-site WebSockets) get 403, on every write and every stream; the daemon's own
origin, configured origins and script clients (no Origin) keep working."""

from __future__ import annotations

import asyncio
import json
import socket
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
import websockets
from api_helpers import TOKEN, RunningDaemon, clean_environment, problem, running_daemon

from aacmm_daemon.api.browser_guard import OriginPolicy, parse_origin, split_authority

FORM = {"Content-Type": "application/x-www-form-urlencoded"}
EVIL = "http://attacker.example"

BODYLESS_WRITES = [
    ("POST", "/v1/parameters/1/activate"),
    ("POST", "/v1/probes/default/activate"),
    ("POST", "/v1/emulator/trigger"),
    ("POST", "/v1/sessions/1/points"),
    ("POST", "/v1/sessions/1/close"),
    ("POST", "/v1/calibrations/1/activate?force=true"),
    ("DELETE", "/v1/sessions/1/points/1"),
]


@pytest.mark.parametrize(("method", "path"), BODYLESS_WRITES)
def test_a_cross_site_form_post_is_refused_before_any_route(
    http: httpx.Client, method: str, path: str
) -> None:
    before = http.get("/v1/parameters/active").json()
    response = http.request(method, path, headers={**FORM, "Origin": EVIL}, content=b"")
    assert problem(response, 403)["type"].endswith(":cross-origin")
    sandboxed = http.request(method, path, headers={**FORM, "Origin": "null"})
    problem(sandboxed, 403)
    assert http.get("/v1/parameters/active").json() == before


def test_a_cross_site_write_without_origin_but_marked_by_fetch_metadata_is_refused(
    http: httpx.Client,
) -> None:
    response = http.post("/v1/emulator/trigger", headers={"Sec-Fetch-Site": "cross-site"})
    problem(response, 403)
    same = http.post("/v1/emulator/trigger", headers={"Sec-Fetch-Site": "same-origin"})
    assert same.status_code == 200, same.text


def test_a_foreign_host_is_misdirected_for_reads_writes_and_streams(
    emulated: RunningDaemon, http: httpx.Client
) -> None:
    for method, path in (("GET", "/v1/sessions"), ("POST", "/v1/emulator/trigger")):
        response = http.request(method, path, headers={"Host": "attacker.example"})
        assert problem(response, 421)["type"].endswith(":misdirected-host")
    port = emulated.daemon.port
    for host in (f"attacker.example:{port}", "127.0.0.1.attacker.example", "", "a b"):
        assert http.get("/healthz", headers={"Host": host}).status_code in (400, 421), host
    for host in (f"localhost:{port}", "localhost", f"127.0.0.1:{port}", "LOCALHOST."):
        assert http.get("/healthz", headers={"Host": host}).status_code == 200, host


def test_the_daemons_own_origin_and_scripts_keep_working(
    emulated: RunningDaemon, http: httpx.Client
) -> None:
    port = emulated.daemon.port
    own = {"Origin": f"http://127.0.0.1:{port}"}
    created = http.post("/v1/sessions", json={"name": "console"}, headers=own)
    assert created.status_code == 201, created.text
    as_localhost = {"Origin": f"http://localhost:{port}", "Host": f"localhost:{port}"}
    assert http.post("/v1/emulator/trigger", headers=as_localhost).status_code == 200
    assert http.post("/v1/emulator/trigger").status_code == 200
    other_port = {"Origin": f"http://127.0.0.1:{port + 1}"}
    problem(http.post("/v1/emulator/trigger", headers=other_port), 403)
    problem(http.post("/v1/emulator/trigger", headers={"Origin": f"https://127.0.0.1:{port}"}), 403)


async def _handshake(url: str, **kwargs: Any) -> tuple[int, dict[str, Any] | None]:
    try:
        async with websockets.connect(url, open_timeout=20, **kwargs) as ws:
            message = json.loads(await asyncio.wait_for(ws.recv(), 20))
            assert message["type"] in ("point", "points", "trigger", "button")
            return 101, None
    except websockets.InvalidStatus as refused:
        return refused.response.status_code, json.loads(refused.response.body)


def test_a_cross_site_websocket_is_refused_and_a_same_origin_one_streams(
    emulated: RunningDaemon,
) -> None:
    url = f"{emulated.ws_url}/v1/points/stream?rate_hz=50"
    port = emulated.daemon.port
    status, body = asyncio.run(_handshake(url, origin=EVIL))
    assert status == 403 and body is not None and body["type"].endswith(":cross-origin")
    rebound = f"ws://rebound.example:{port}/v1/points/stream"
    with socket.create_connection(("127.0.0.1", port)) as sock:
        assert asyncio.run(_handshake(rebound, sock=sock))[0] == 421
    assert asyncio.run(_handshake(url, origin=f"http://127.0.0.1:{port}"))[0] == 101
    assert asyncio.run(_handshake(url))[0] == 101


def test_server_sent_events_from_a_foreign_origin_are_refused(http: httpx.Client) -> None:
    response = http.get("/v1/points/events", headers={"Origin": EVIL})
    problem(response, 403)


@pytest.fixture(scope="module")
def guarded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningDaemon]:
    with pytest.MonkeyPatch.context() as patch:
        clean_environment(patch)
        patch.setenv("AACMM_API_TOKEN", TOKEN)
        patch.setenv("AACMM_CORS_ORIGINS", "http://cad.example:3000")
        patch.setenv("AACMM_ALLOWED_HOSTS", "cmm-pc.local")
        with running_daemon(tmp_path_factory.mktemp("guarded"), "--emulator") as running:
            yield running


def test_with_a_token_a_foreign_origin_is_still_refused(guarded: RunningDaemon) -> None:
    auth = {"Authorization": f"Bearer {TOKEN}"}
    with guarded.client() as client:
        problem(client.post("/v1/emulator/trigger", headers={**auth, "Origin": EVIL}), 403)
        allowed = {**auth, "Origin": "http://cad.example:3000"}
        assert client.post("/v1/emulator/trigger", headers=allowed).status_code == 200
        named = {**auth, "Host": "cmm-pc.local:8780"}
        assert client.post("/v1/emulator/trigger", headers=named).status_code == 200
    url = f"{guarded.ws_url}/v1/points/stream?rate_hz=50"
    assert asyncio.run(_handshake(url, origin=EVIL, additional_headers=auth))[0] == 403
    assert asyncio.run(_handshake(url, origin="http://cad.example:3000"))[0] == 101


def test_authorities_and_origins_parse_as_browsers_send_them() -> None:
    assert split_authority("[::1]:8780") == ("[::1]", 8780)
    assert split_authority("Example.COM.") == ("example.com", None)
    for bad in ("", "a:b", "x:99999", "[::1", "a/b", "u@h", "::1"):
        assert split_authority(bad) is None, bad
    assert parse_origin("http://localhost") == ("http", "localhost", 80)
    assert parse_origin("null") is None and parse_origin("file://") is None
    policy = OriginPolicy.build("0.0.0.0", ["cmm-pc.local:8780"], ["*"])
    assert policy.host_allowed("192.168.10.5:8780", "192.168.10.5")
    assert not policy.host_allowed("192.168.10.6:8780", "192.168.10.5")
    assert policy.host_allowed("cmm-pc.local:8780", None)
    assert not policy.host_allowed("cmm-pc.local:8781", None)
    assert policy.origin_allowed("http://anywhere.example", "http", "x")
