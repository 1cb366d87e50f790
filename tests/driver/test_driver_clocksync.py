"""Clock sync regression on synthetic round trips, and widening of 32-bit device times."""

from __future__ import annotations

import numpy as np
import pytest

from aacmm_daemon.driver import ClockSync

HZ = 1_000_000


def simulate(drift_ppm: float, offset_ticks: int, seed: int) -> tuple[ClockSync, callable]:
    """Round trips as the link makes them: a fast burst, then about one per second."""
    rng = np.random.default_rng(seed)
    rate = HZ * (1 + drift_ppm * 1e-6)
    boot = 100.0

    def device(t: float) -> int:
        return offset_ticks + int((t - boot) * rate)

    sync = ClockSync(HZ)
    t = 1000.0
    instants = [t + 0.02 * k for k in range(20)] + [t + 0.4 + 0.98 * k for k in range(30)]
    for sent in instants:
        # As measured on a pty: a steady way out, a way back that takes all the extra delay.
        out = 35e-6 + rng.exponential(3e-6)
        back = 35e-6 + rng.exponential(60e-6)
        if rng.random() < 0.1:
            back += rng.uniform(1e-3, 20e-3)
        sync.add(sent, sent + out + back, device(sent + out))
    return sync, device


@pytest.mark.parametrize(("drift_ppm", "seed"), [(0.0, 1), (45.0, 2), (-80.0, 3), (500.0, 4)])
def test_regression_tracks_offset_and_drift(drift_ppm: float, seed: int) -> None:
    sync, device = simulate(drift_ppm, offset_ticks=987_654_321, seed=seed)
    assert sync.drift_ppm == pytest.approx(drift_ppm, abs=1.0)
    for t in (1000.5, 1020.0, 1029.0, 1030.0):
        ticks = device(t)
        assert abs(sync.host_time_one(ticks) - t) < 20e-6
        assert abs(sync.device_ticks(t) - ticks) < 20
    ticks = np.array([device(1029.0), device(1029.5)], dtype=np.int64)
    np.testing.assert_allclose(sync.host_time(ticks), [1029.0, 1029.5], rtol=0, atol=20e-6)


def test_the_prior_keeps_the_slope_nominal_from_a_single_pair() -> None:
    sync = ClockSync(HZ)
    sync.add(10.0, 10.0001, 5_000)
    assert sync.frequency_hz == pytest.approx(HZ)
    assert sync.host_time_one(6_000) == pytest.approx(10.00105, abs=1e-9)
    assert sync.offset_us(10.00105, 100.0) == pytest.approx(110.00105e6 - 6_000, abs=1e-3)
    assert sync.min_rtt_s == pytest.approx(100e-6)


def test_widening_crosses_the_32_bit_wrap() -> None:
    sync = ClockSync(HZ)
    base = 5 * 2**32 - 1000
    sync.add(0.0, 0.0, base)
    times = np.array([2**32 - 900, 2**32 - 1, 0, 5, 2000], dtype=np.uint32)
    widened = sync.widen(times, 0.003)  # received 3 ms after the CLOCK reply
    assert widened.tolist() == [base + 100, base + 999, base + 1000, base + 1005, base + 3000]
    assert sync.widen_event(2**32 - 500, 0.0) == base + 500, "an event lies before now"
    assert sync.last_clock == base


@pytest.mark.parametrize("clock_hz", [1_000_000, 2**31 + 12_345, 2**32 - 1])
def test_a_slow_stream_at_any_legal_clock_rate_is_dated_in_the_right_wrap(clock_hz: int) -> None:
    """SPEC section 13 (1.1): at a clock above 2 GHz, 2^31 ticks are less than a second, so a
    1 Hz stream's samples are more than that apart and after the last CLOCK reply; each is
    unwrapped against the estimated device clock when it arrived."""
    sync = ClockSync(clock_hz)
    boot = 7 * 2**32 + 123_456  # the clock at host instant 0
    sync.add(0.0, 100e-6, boot + clock_hz // 20_000)
    for k in range(1, 40):  # 1 Hz samples, no CLOCK reply in between, 2 ms on the way
        latched = boot + k * clock_hz
        widened = sync.widen(np.array([latched % 2**32], dtype=np.uint32), k + 0.002)
        assert int(widened[0]) == latched, k
        assert sync.widen_event(latched % 2**32, k + 0.002) == latched


def test_a_late_answer_of_a_1_1_device_does_not_shift_the_clock() -> None:
    """A 1.1 device reads its clock just before its CLOCK frame leaves (SPEC section 13), so
    a device that takes 15 ms to answer puts all of that before the read; the midpoint of the
    round trip (right for a 1.0 device, which may read it at any instant) is 7.5 ms off."""
    rng = np.random.default_rng(9)

    def device(t: float) -> int:
        return 42_000_000 + int((t - 1000.0) * HZ)

    late = ClockSync(HZ, upstream_s=50e-6)
    middle = ClockSync(HZ)
    for k in range(30):
        sent = 1000.0 + 0.1 * k
        answered = sent + 40e-6 + 15e-3 + rng.uniform(0, 2e-3)  # processing, then the read
        received = answered + 50e-6 + rng.exponential(10e-6)
        for sync in (late, middle):
            sync.add(sent, received, device(answered))
    t = 1003.0
    assert abs(late.host_time_one(device(t)) - t) < 100e-6
    assert abs(middle.host_time_one(device(t)) - t) > 5e-3


def test_an_event_replayed_from_long_ago_is_placed_in_the_past() -> None:
    sync = ClockSync(HZ)
    base = 5 * 2**32 - 1000
    sync.add(100.0, 100.0, base)
    for age in (0, 1, 2**31 + 5, 2**32 - sync.margin_ticks - 1):
        assert sync.widen_event((base - age) % 2**32, 100.0) == base - age
    assert sync.widen_event((base + 10_000) % 2**32, 100.01) == base + 10_000, "latched just now"


def test_widening_needs_a_clock_and_pairs_must_be_ordered() -> None:
    sync = ClockSync(HZ)
    assert not sync.ready
    with pytest.raises(RuntimeError, match="CLOCK"):
        sync.widen(np.zeros(1, dtype=np.uint32), 0.0)
    with pytest.raises(ValueError, match="round trip"):
        sync.add(2.0, 1.0, 0)
    with pytest.raises(ValueError, match="positive"):
        ClockSync(0)


def test_drift_is_followed_when_only_the_first_burst_was_fast() -> None:
    """An idle device answers the handshake burst quickly; once it streams, every round trip
    is slow and the way out varies by hundreds of µs. The rate must come from the slow pairs."""
    rng = np.random.default_rng(5)
    rate = HZ * (1 + 60e-6)

    def device(t: float) -> int:
        return int((t - 900.0) * rate)

    sync = ClockSync(HZ)
    handshake = [(1000.0 + 0.0007 * k, 30e-6, 30e-6) for k in range(8)]
    streaming = [1000.01 + 0.05 * k for k in range(60)] + [1003.5 + 0.98 * k for k in range(40)]
    slow = [(t, rng.uniform(50e-6, 600e-6), rng.uniform(150e-6, 800e-6)) for t in streaming]
    for sent, out, back in handshake + slow:
        sync.add(sent, sent + out + back, device(sent + out))
    assert sync.drift_ppm == pytest.approx(60.0, abs=10.0)
    for t in (1030.0, 1042.0, 1043.0):
        assert abs(sync.host_time_one(device(t)) - t) < 100e-6
