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
