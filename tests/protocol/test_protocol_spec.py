"""SPEC.md's tables agree with the code, so the normative text cannot drift from it."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from firmware_protocol import PAYLOAD_LENGTH, MessageType
from firmware_protocol.rates import line_rate_table, uart_frames_per_s, usb_cdc_frames_per_s

SPEC = (Path(__file__).resolve().parents[2] / "firmware_protocol" / "SPEC.md").read_text(
    encoding="utf-8"
)


def test_catalogue_matches_payload_lengths() -> None:
    rows = re.findall(r"^\| 0x([0-9A-F]{2}) \| (\w+) \| .+? \| (\d+) \| (\d+) \|$", SPEC, re.M)
    table = {int(code, 16): (name, int(length), int(size)) for code, name, length, size in rows}
    assert table == {
        int(t): (t.name, PAYLOAD_LENGTH[t], PAYLOAD_LENGTH[t] + 6) for t in MessageType
    }


@pytest.mark.parametrize("message_type", list(MessageType), ids=lambda t: t.name)
def test_each_message_section_sums_to_its_length(message_type: MessageType) -> None:
    heading = f"### 0x{int(message_type):02X} {message_type.name} "
    section = re.split(r"\n#{2,4} ", SPEC.split(heading, 1)[1], maxsplit=1)[0]
    assert f"LEN {PAYLOAD_LENGTH[message_type]})" in section.splitlines()[0]
    rows = re.findall(r"^\| (\d+) \| (\d+) \| [\w\[\]0-9]+ \| \w+ \|", section, re.M)
    offset = 0
    for start, size in rows:
        assert int(start) == offset, f"{message_type.name} field at {start}, expected {offset}"
        offset += int(size)
    assert offset == PAYLOAD_LENGTH[message_type]


def test_line_rate_table_matches_rates_module() -> None:
    assert int(uart_frames_per_s(921_600)) == 2560
    assert int(usb_cdc_frames_per_s()) == 25_000
    for link, peak, recommended in line_rate_table():
        label = link.replace("UART ", "").replace(" baud", "")
        if label.isdigit():
            label = f"UART {int(label):,} baud".replace(",", " ")
            row = next(line for line in SPEC.splitlines() if line.startswith(f"| {label} |"))
            cells = [c.strip().replace(" ", "") for c in row.strip("|").split("|")]
            assert cells[2:] == [str(peak), str(recommended)]


def section(number: str) -> str:
    """The text of one numbered section (or subsection) of SPEC.md, up to the next heading."""
    return re.split(r"^#{2,3} ", SPEC.split(f" {number} ", 1)[1], maxsplit=1, flags=re.M)[0]


def test_every_resend_request_in_the_text_uses_one_count_that_covers_a_recommended_ring() -> None:
    counts = {int(n) for n in re.findall(r"RESEND_EVENTS\([^()]*?, (\d+)\)", SPEC)}
    minimum_ring, recommended_ring = map(
        int, re.search(r"at\s+least (\d+), RECOMMENDED (\d+)", section("11.3")).groups()
    )
    assert len(counts) == 1, f"SPEC.md asks for events with different counts: {counts}"
    (count,) = counts
    assert minimum_ring <= recommended_ring <= count <= 0xFFFF  # count is a u16


def test_the_stale_timeout_default_is_the_daemons_and_meets_the_lower_limit() -> None:
    from aacmm_daemon.config import Settings

    stated = float(re.search(r"the daemon's default is ([\d.]+) s", section("14.")).group(1))
    fields = Settings.model_fields
    default, rate = fields["stale_timeout_s"].default, fields["stream_rate_hz"].default
    assert stated == default
    assert default >= min(max(10 / rate, 0.1), 2.5)  # section 14, "Stale link"
