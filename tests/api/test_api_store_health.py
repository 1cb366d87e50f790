"""A full disk answers 507 and shows in /healthz and /metrics until a write succeeds again; a
truncated store stops `serve` at start-up with a message saying what to do."""

from __future__ import annotations

from pathlib import Path

import httpx
import pytest
from api_helpers import RunningDaemon, clean_environment, problem

from aacmm_daemon.cli import main
from aacmm_daemon.daemon import STORE_FILE


def _limit_pages(emulated: RunningDaemon, extra_pages: int | None) -> None:
    """SQLite's size limit (max_page_count) gives the SQLITE_FULL a full disk gives."""
    db = emulated.context.store._db
    pages = db.read(lambda conn: conn.execute("PRAGMA page_count").fetchone()[0])
    limit = 1 << 30 if extra_pages is None else pages + extra_pages
    db.write(lambda conn: conn.execute(f"PRAGMA max_page_count = {limit}").fetchone())


def test_a_full_disk_is_507_and_degrades_healthz_until_a_write_succeeds(
    emulated: RunningDaemon, http: httpx.Client
) -> None:
    assert http.get("/healthz").json()["status"] == "ok"
    _limit_pages(emulated, 0)
    try:
        for attempt in range(2000):  # until the last page is full
            response = http.post("/v1/sessions", json={"name": f"filling {attempt} " + "x" * 180})
            if response.status_code != 201:
                break
        assert problem(response, 507)["type"].endswith(":insufficient-storage")
        health = http.get("/healthz")
        assert health.status_code == 200
        assert health.json()["status"] == "degraded" and health.json()["store"] == "full"
        metrics = http.get("/metrics").text
        assert "aacmm_store_full 1.0" in metrics
    finally:
        _limit_pages(emulated, None)
    assert http.post("/v1/sessions", json={"name": "after"}).status_code == 201
    assert http.get("/healthz").json()["status"] == "ok"


def test_serve_refuses_an_empty_store_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    clean_environment(monkeypatch)
    data = tmp_path / "data"
    data.mkdir()
    (data / STORE_FILE).touch()
    argv = ["serve", "--emulator", "--data-dir", str(data), "--http-port", "0"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "is empty (0 bytes)" in err and "move it away" in err
    assert (data / STORE_FILE).stat().st_size == 0
