"""Temperatures through the HTTP API: a 1.1 emulator at 26 °C, on a real daemon."""

from __future__ import annotations

import httpx
import pytest
from api_helpers import wait_until


@pytest.fixture(scope="module")
def emulator_options() -> tuple[str, ...]:
    return ("--temperature", "26")


def test_device_and_latest_point_carry_the_temperatures(http: httpx.Client) -> None:
    def reported() -> bool:
        return bool(http.get("/v1/device").json()["temperature"]["temperatures_c"])

    wait_until(reported, 10.0)
    status = http.get("/v1/device").json()
    assert status["protocol_version"] == "1.1"
    assert status["temperature"]["temperatures_c"] == [26.0] * 6
    assert status["temperature"]["refusing_triggers"] is False
    latest = http.get("/v1/points/latest").json()
    assert latest["temperatures_c"] == [26.0] * 6


def test_captured_points_keep_the_temperature_they_were_taken_at(http: httpx.Client) -> None:
    wait_until(lambda: bool(http.get("/v1/device").json()["temperature"]["temperatures_c"]), 10.0)
    session = http.post("/v1/sessions", json={"name": "warm", "kind": "reference"}).json()["id"]
    response = http.post(f"/v1/sessions/{session}/points", json={"reference_mm": [1.0, 2.0, 3.0]})
    assert response.status_code == 201, response.text
    assert response.json()["temperatures_c"] == [26.0] * 6
    (listed,) = http.get(f"/v1/sessions/{session}/points").json()["points"]
    assert listed["temperatures_c"] == [26.0] * 6
