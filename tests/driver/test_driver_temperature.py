"""Arm temperatures on the host: the monitor's state and gating, and end to end on a real pty
(a 1.1 emulator with a temperature profile): thermal compensation and refused triggers."""

from __future__ import annotations

import numpy as np
from driver_rig import wait_for

from aacmm_daemon.driver.temperature import TemperatureMonitor
from aacmm_daemon.emulator import EmulatedArm
from aacmm_daemon.emulator.temperature import TemperatureProfile
from aacmm_daemon.kinematics import paper_truth, probe_points
from aacmm_daemon.kinematics.error_scenarios import thermal_block, with_errors
from aacmm_daemon.kinematics.thermal import at_uniform

POSE = [12.0, -30.0, 55.0, 20.0, -45.0, 10.0]


def calibrated_at(celsius: float):
    """The paper's truth with a carbon-fibre thermal block, calibrated at `celsius`."""
    return with_errors(paper_truth(), seed=0, thermal=thermal_block(), excess_k=celsius - 20.0)


def test_drift_rate_and_refusal() -> None:
    monitor = TemperatureMonitor(max_drift_k=2.0, max_rate_k_per_min=1.0, refuse_triggers=True)
    monitor.set_parameters(calibrated_at(21.0))
    assert monitor.update([21.0] * 6, 0.0)
    assert not monitor.update([21.004] * 6, 1.0), "below APPLY_STEP_K: no rebuild"
    state = monitor.state()
    assert state.drift_k is not None and state.drift_k < 0.01
    assert state.rate_k_per_min is None and monitor.trigger_refusal() is None
    assert monitor.update([21.5] * 6, 20.0)
    assert monitor.state().rate_k_per_min == 1.5  # 0.5 K in 20 s
    assert "K/min" in (monitor.trigger_refusal() or "")
    monitor.update([23.5, None, 23.5, 23.5, 23.5, 23.5], 200.0)
    state = monitor.state()
    assert state.drift_k == 2.5 and "since its calibration" in (state.refusal or "")
    assert state.to_dict()["temperatures_c"][1] is None
    monitor.configure(
        max_drift_k=2.0, max_rate_k_per_min=None, refuse_triggers=False, interval_ms=500
    )
    assert monitor.trigger_refusal() is None and monitor.state().refusal is not None


def test_without_a_calibration_temperature_the_first_readings_are_the_reference() -> None:
    monitor = TemperatureMonitor(max_drift_k=1.0)
    monitor.set_parameters(paper_truth())
    monitor.update([24.0, 24.2], 0.0)
    monitor.update([25.5, 25.0], 30.0)
    assert monitor.state().drift_k == 1.5


def test_compensation_follows_the_arms_temperature(rig) -> None:
    truth = calibrated_at(20.0)
    arm = EmulatedArm(truth, seed=41, temperature=TemperatureProfile.parse("27"))
    arm.set_pose(POSE)
    r = rig(arm, start=False)
    r.link.model.temperatures.configure(
        max_drift_k=None, max_rate_k_per_min=None, refuse_triggers=False, interval_ms=100
    )
    r.link.model.set(1, truth)
    r.start()
    wait_for(lambda: r.link.model.temperatures.readings is not None, 10.0, "a TEMPERATURE")
    assert r.link.model.temperatures.readings == (27.0,) * 6
    seen = sum(len(b) for b in r.batches())
    wait_for(lambda: r.points_since(seen) > 0, 5.0, "points after the temperature")
    last = r.batches()[-1]
    warm = probe_points(at_uniform(truth, 27.0), last.q_deg)
    assert np.abs(last.xyz_mm - warm).max() < 1e-9
    assert np.abs(probe_points(truth, last.q_deg) - warm).max() > 0.005, "7 K is visible"


def test_triggers_are_refused_while_the_arm_is_off_its_calibration_temperature(rig) -> None:
    truth = calibrated_at(20.0)
    arm = EmulatedArm(truth, seed=42, temperature=TemperatureProfile.parse("26"))
    arm.set_pose(POSE)
    r = rig(arm, start=False)
    r.link.model.temperatures.configure(
        max_drift_k=3.0, max_rate_k_per_min=None, refuse_triggers=True, interval_ms=100
    )
    r.link.model.set(1, truth)
    r.start()
    wait_for(lambda: r.link.model.temperatures.readings is not None, 10.0, "a TEMPERATURE")
    arm.trigger()
    wait_for(lambda: r.link.stats().triggers_rejected == 1, 5.0, "the refused trigger")
    assert r.triggers() == []
    assert "since its calibration" in (r.link.model.temperatures.state().refusal or "")
