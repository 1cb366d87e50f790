"""Transport: low-latency mode is asked of real serial devices only, and never fails an open;
`receive` returns what arrived, nothing when nothing did, an error once the other end is gone."""

from __future__ import annotations

import logging
import os
import pty
import tty
from collections.abc import Iterator
from pathlib import Path

import pytest
import serial

from aacmm_daemon.driver import Transport, TransportError
from aacmm_daemon.driver.transport import is_pty, request_low_latency


@pytest.fixture
def pty_slave() -> Iterator[str]:
    master, slave = pty.openpty()
    try:
        yield os.ttyname(slave)
    finally:
        os.close(slave)
        os.close(master)


def test_a_pty_opens_without_asking_for_low_latency(pty_slave: str) -> None:
    transport = Transport(pty_slave)
    transport.open()
    try:
        assert transport.is_open
        assert transport.low_latency is None, "a pty has no adapter timer to shorten"
    finally:
        transport.close()


def test_a_device_without_low_latency_mode_is_logged_not_fatal(
    pty_slave: str, caplog: pytest.LogCaptureFixture
) -> None:
    with serial.Serial(pty_slave) as port, caplog.at_level(logging.DEBUG):
        assert request_low_latency(port, pty_slave) is False
    assert "no low-latency mode" in caplog.text
    assert all(record.levelno == logging.DEBUG for record in caplog.records)


def test_pty_detection(pty_slave: str) -> None:
    assert is_pty(pty_slave)
    assert not is_pty(os.devnull), "a character device, but no terminal"
    assert not is_pty("/nonexistent/ttyUSB0")


def test_a_url_is_not_asked_for_low_latency() -> None:
    transport = Transport("loop://")
    transport.open()
    try:
        assert transport.low_latency is None
    finally:
        transport.close()


def test_receive_returns_what_the_other_end_wrote_and_nothing_once_it_is_read() -> None:
    master, slave = pty.openpty()
    try:
        tty.setraw(slave)
        transport = Transport(os.ttyname(slave))
        transport.open()
        try:
            os.write(master, b"\xa5frame")
            assert transport.receive(5.0) == b"\xa5frame"
            assert transport.receive(0.0) == b"", "nothing more is there"
        finally:
            transport.close()
    finally:
        os.close(slave)
        os.close(master)


def test_receive_on_a_pty_whose_other_end_closed_is_a_transport_error() -> None:
    master, slave = pty.openpty()
    transport = Transport(os.ttyname(slave))
    transport.open()
    try:
        os.close(master)
        with pytest.raises(TransportError):
            transport.receive(5.0)
    finally:
        transport.close()
        os.close(slave)


def test_a_url_without_a_descriptor_is_read_through_pyserial() -> None:
    transport = Transport("loop://")
    transport.open()
    try:
        assert transport.receive(0.0) == b""
        transport.write(b"\xa5frame")
        assert transport.receive(5.0) == b"\xa5frame"
    finally:
        transport.close()


def test_a_spy_url_logs_what_it_receives(tmp_path: Path) -> None:
    """spy:// logs what passes in its own read: the descriptor is not read around it."""
    master, slave = pty.openpty()
    log_file = tmp_path / "spy.txt"
    try:
        tty.setraw(slave)
        transport = Transport(f"spy://{os.ttyname(slave)}?file={log_file}")
        transport.open()
        try:
            os.write(master, b"frame")
            assert transport.receive(5.0) == b"frame"
        finally:
            transport.close()
    finally:
        os.close(slave)
        os.close(master)
    assert " RX " in log_file.read_text(), "the spy saw the read"
