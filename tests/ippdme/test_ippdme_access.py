"""Who may connect: loopback by default, other clients only from the allow-list."""

from __future__ import annotations

import pytest
from ippdme_helpers import FakeMachine
from pydantic import ValidationError

from aacmm_daemon.ippdme.server import IppDmeServer
from aacmm_daemon.settings import Settings


def test_a_network_address_needs_an_allow_list() -> None:
    with pytest.raises(ValidationError, match="ippdme_allow is empty"):
        Settings(ippdme_port=1294, ippdme_host="0.0.0.0")
    settings = Settings(ippdme_port=1294, ippdme_host="0.0.0.0", ippdme_allow="10.0.0.5")
    assert settings.ippdme_allow == ["10.0.0.5"]
    with pytest.raises(ValidationError, match="not an IP address"):
        Settings(ippdme_allow=["pc-dmis.local"])


def test_only_loopback_and_listed_clients_are_served() -> None:
    server = IppDmeServer(FakeMachine(), allow=["10.0.0.5", "192.168.7.0/24"])
    assert server.allowed("127.0.0.1") and server.allowed("::1")
    assert server.allowed("10.0.0.5") and server.allowed("192.168.7.200")
    assert server.allowed("::ffff:10.0.0.5")
    assert not server.allowed("10.0.0.6") and not server.allowed("not an address")
    assert not IppDmeServer(FakeMachine()).allowed("10.0.0.5")
