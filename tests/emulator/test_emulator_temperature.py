"""The emulated arm's temperature: profiles on the device clock, expansion of the truth, and
SPEC section 19 (SET_TEMPERATURE_REPORTS, TEMPERATURE) on the device side."""

from __future__ import annotations

import numpy as np
import pytest

from aacmm_daemon.emulator.arm import EmulatedArm
from aacmm_daemon.emulator.device import DeviceEngine
from aacmm_daemon.emulator.temperature import TemperatureProfile, TemperatureProfileError
from firmware_protocol import (
    Ack,
    Nak,
    SetTemperatureReports,
    StreamDecoder,
    Temperature,
    encode,
)


class FakeTime:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_profiles() -> None:
    assert TemperatureProfile.parse("23.5").at(1e6) == 23.5
    ramp = TemperatureProfile.parse("ramp:20:30:600")
    assert [ramp.at(t) for t in (-1, 0, 300, 600, 900)] == [20, 20, 25, 30, 30]
    warm = TemperatureProfile.parse("warmup:20:28:900")
    assert warm.at(0) == 20 and warm.at(900) == pytest.approx(28 - 8 / np.e)
    for bad in ("hot", "ramp:20:30", "ramp:20:30:0", "warmup:20:90:10", "constant:x"):
        with pytest.raises(TemperatureProfileError):
            TemperatureProfile.parse(bad)


def test_truth_expands_on_the_device_clock() -> None:
    clock = FakeTime()
    arm = EmulatedArm(
        time_source=clock, temperature=TemperatureProfile.parse("ramp:20:30:100"), seed=1
    )
    arm.set_pose([10.0, -35.0, 60.0, 20.0, -40.0, 15.0])
    cold = arm.true_point()
    assert arm.temperatures_c() == (20.0,) * 6
    clock.now += 100.0
    assert arm.temperatures_c() == (30.0,) * 6
    grown = np.linalg.norm(arm.true_point()) - np.linalg.norm(cold)
    assert 0.005 < grown < 0.5  # 10 K on a carbon-fibre arm of about 1.5 m reach


def frames(engine: DeviceEngine, data: bytes, now: float) -> list[object]:
    return [f.message for f in StreamDecoder().feed(b"".join(engine.receive(data, now)))]


def test_reports_after_the_ack_then_every_interval() -> None:
    clock = FakeTime()
    arm = EmulatedArm(time_source=clock, temperature=TemperatureProfile.parse("ramp:20:30:10"))
    engine = DeviceEngine(arm)
    ack, first = frames(engine, encode(SetTemperatureReports(1000), 4), clock.now)
    assert ack == Ack(4, 0x87)
    assert isinstance(first, Temperature) and first.celsius() == (20.0,) * 6
    assert engine.next_due() == pytest.approx(clock.now + 1.0)
    clock.now += 5.0
    (report,) = [f.message for f in StreamDecoder().feed(b"".join(engine.poll(clock.now)))]
    assert report.celsius() == (25.0,) * 6 and report.valid_mask == 0b111111
    assert frames(engine, encode(SetTemperatureReports(0), 5), clock.now) == [Ack(5, 0x87)]
    assert engine.next_due() is None


@pytest.mark.parametrize(
    ("arm_options", "interval", "error"),
    [
        ({"temperature": TemperatureProfile.parse("25")}, 50, 2),
        ({"temperature": TemperatureProfile.parse("25")}, 60_001, 2),
        ({}, 1000, 3),
        ({"temperature": TemperatureProfile.parse("25"), "protocol_version": (1, 0)}, 1000, 1),
    ],
)
def test_refusals(arm_options: dict, interval: int, error: int) -> None:
    clock = FakeTime()
    engine = DeviceEngine(EmulatedArm(time_source=clock, **arm_options))
    assert frames(engine, encode(SetTemperatureReports(interval), 9), clock.now) == [
        Nak(9, 0x87, error)
    ]
