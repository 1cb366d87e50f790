"""Clock-sync figures: the driver's clock line against the emulator's drifting clock.

Run: ``python benchmarks/clock_sync.py`` (about 15 s; ``--quick`` for a shorter run).
Every figure is printed next to a baseline measured in the same run: the error of the
round-trip bound fit (ClockSync) against the naive last-midpoint estimate, and, replayed on
the same round trips, against a Klipper-style decayed regression (the method of Klipper's
clocksync.py: EMA regression of clock on send time, offset half the best RTT).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from aacmm_daemon.driver import ArmLink, ClockSync, PointPipeline
from aacmm_daemon.emulator import EmulatedArm, PtyEmulator


def klipper_predictor(pairs: np.ndarray, hz: float) -> tuple[float, float, float]:
    """(host s, ticks, ticks per s) after Klipper's clocksync.py: an exponential moving
    regression of clock on send time (decay 1/30 per pair), placed half the best RTT late."""
    decay = 1.0 / 30.0
    time_avg, clock_avg = pairs[0, 0], pairs[0, 1]
    time_var, covariance, min_half_rtt = 0.0, 0.0, pairs[0, 2] / 2
    frequency = hz
    for sent, clock, rtt in pairs[1:]:
        min_half_rtt = min(min_half_rtt, rtt / 2)
        dt = sent - time_avg
        time_avg += decay * dt
        time_var = (1 - decay) * (time_var + dt * dt * decay)
        dc = clock - clock_avg
        clock_avg += decay * dc
        covariance = (1 - decay) * (covariance + dt * dc * decay)
        frequency = covariance / time_var if time_var > 0 else hz
    return time_avg + min_half_rtt, clock_avg, frequency


def replay_round_trips(pairs: np.ndarray, read_at: np.ndarray, hz: int) -> tuple[float, float]:
    """Max error (µs) predicting each next pair's true read instant from the pairs before it."""
    ours, klipper = [], []
    for i in range(6, len(pairs) - 1):
        sync = ClockSync(hz)
        for sent, clock, rtt in pairs[: i + 1]:
            sync.add(sent, sent + rtt, int(clock))
        ticks = pairs[i + 1, 1]
        ours.append(sync.host_time_one(int(ticks)) - read_at[i + 1])
        host0, clock0, frequency = klipper_predictor(pairs[: i + 1], hz)
        klipper.append(host0 + (ticks - clock0) / frequency - read_at[i + 1])
    return np.abs(ours).max() * 1e6, np.abs(klipper).max() * 1e6


def clock_error(seconds: float) -> None:
    print(f"\n== clock sync vs the emulator's clock (drift +50 ppm, {seconds:.0f} s) ==")
    arm = EmulatedArm(seed=5, clock_drift_ppm=50.0, clock_offset_ticks=2**32 - 3_000_000)
    with PtyEmulator(arm) as port:
        pipeline = PointPipeline()
        sub = pipeline.subscribe(max_points=1 << 20)
        link = ArmLink(port.path, pipeline)
        link.start()
        assert link.wait_connected(5.0), link.last_error
        time.sleep(3.0)
        sub.drain()
        sync = link.protocol.measurement.clock_sync
        errors, naive = [], []
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            time.sleep(0.05)
            t = time.monotonic()
            ticks = arm.device_ticks(t)
            errors.append(sync.host_time_one(ticks) - t)
            sent, clock, rtt = sync._pairs[-1]
            midpoint = sync._x0 + sent + rtt / 2
            naive.append(midpoint + (ticks - sync._y0 - clock) / arm.clock.hz - t)
        wall = time.time() - time.monotonic()
        batches = [b for b in sub.drain() if hasattr(b, "xyz_mm")]
        device_us = np.concatenate([b.device_time_us for b in batches])
        host = np.concatenate([b.host_time for b in batches])
        truth = np.array([arm.clock.host_time(int(t)) for t in device_us]) + wall
        stats = link.stats()
        link.stop()
    pairs = np.array(sync._pairs)
    read_at = np.array([arm.clock.host_time(int(c) + sync._y0) for c in pairs[:, 1]]) - sync._x0
    way_out, way_back = read_at - pairs[:, 0], pairs[:, 0] + pairs[:, 2] - read_at
    floor = abs(way_back.min() - way_out.min()) / 2 * 1e6
    e, n = np.abs(errors) * 1e6, np.abs(naive) * 1e6
    p = np.abs(host - truth) * 1e6
    print(
        f"round-trip bound fit: max {e.max():.1f} us, p99 {np.percentile(e, 99):.1f} us, rms "
        f"{np.sqrt(np.mean(e**2)):.1f} us; drift estimate {stats.clock_drift_ppm:.1f} ppm"
    )
    print(
        f"fastest way out {way_out.min() * 1e6:.1f} us, back {way_back.min() * 1e6:.1f} us: "
        f"a host cannot see this split, so about {floor:.1f} us is the floor"
    )
    ours, klipper = replay_round_trips(pairs, read_at, arm.clock.hz)
    print(
        f"replayed on its {len(pairs)} round trips, next read instant: bound fit {ours:.1f} us, "
        f"Klipper-style decayed regression {klipper:.1f} us (max; x{klipper / ours:.1f})"
    )
    print(f"naive last-midpoint, nominal rate: max {n.max():.1f} us  (x{n.max() / e.max():.1f})")
    print(f"host_time of {len(p)} points vs the emulator's sample instants: max {p.max():.1f} us")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a shorter run, rougher figures")
    clock_error(3.0 if parser.parse_args().quick else 8.0)


if __name__ == "__main__":
    main()
