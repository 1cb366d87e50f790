"""What each error model leaves behind on an arm with harmonics, warmth and compliance.

Truth: the paper's arm with its Table 2 errors, encoder harmonics of 5, 10 and 30 arc-seconds
on every coefficient of every joint, link masses with 2 µrad/(N·m) of compliance on every
joint, a carbon-fibre arm (aluminium joints) at +5 K. Data: seeded uniform poses with 5 µm
of noise per coordinate on the reference points; validation: 300 other poses at the same
temperature, and 300 taken 5 K cooler (the arm at 20 °C) to show what the thermal block is
for. Figures are ratios to the noise floor of the same run (the validation residual of the
TRUE geometry: what noise alone leaves), and the smallest pose count (of POSE_LADDER) whose
validation RMS is within 1.15x of it. Last, real-time compensation (Compensator.batch over
SAMPLE records) with every block against plain DH.

    python benchmarks/error_model.py
"""

from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np

from aacmm_daemon.driver.compensation import ActiveModel, Compensator
from aacmm_daemon.kinematics import ForwardModel, ParameterSet, identify, paper_truth
from aacmm_daemon.kinematics.error_scenarios import (
    compliance_block,
    thermal_block,
    with_errors,
)
from aacmm_daemon.kinematics.thermal import at_uniform
from firmware_protocol import SAMPLE_RECORD

NOISE_MM = 0.005
WARM_K = 5.0
POSE_LADDER = (40, 60, 100, 150, 250, 400)
VALIDATION_POSES = 300
TARGET = 1.15
COMPLIANCE = 2.0
MODELS = (
    "dh",
    "dh+harmonics",
    "dh+thermal",
    "dh+harmonics+thermal",
    "dh+harmonics+compliance+thermal",
)


def poses(seed: int, count: int) -> np.ndarray:
    return 180.0 - np.random.default_rng(seed).uniform(0.0, 360.0, (count, 6))


def measure(arm: ParameterSet, q: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    exact = ForwardModel(arm).points_rad(np.radians(q))
    noise = np.random.default_rng(seed).normal(0.0, NOISE_MM, exact.shape)
    return exact + noise, noise


def rms(errors: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


def nominal_for(model: str) -> ParameterSet:
    """What the technician starts from: the drawing, plus the blocks' fixed data it needs."""
    nominal = ParameterSet.nominal()
    if "compliance" in model:
        nominal = replace(nominal, terms=replace(nominal.terms, compliance=compliance_block()))
    if "thermal" in model:
        nominal = with_errors(nominal, seed=0, thermal=thermal_block(), excess_k=WARM_K)
    return nominal


def validation_ratio(
    found: ParameterSet, truth: ParameterSet, q: np.ndarray, seed: int, kelvin: float
) -> float:
    """Validation RMS over the noise floor at reference + `kelvin` (sensors read it)."""
    true_arm, arm = at_uniform(truth, 20.0 + kelvin), at_uniform(found, 20.0 + kelvin)
    reference, noise = measure(true_arm, q, seed)
    return rms(ForwardModel(arm).points_rad(np.radians(q)) - reference) / rms(noise)


def model_figures(truth: ParameterSet, model: str) -> tuple[float, float, int | None]:
    """Ratios at the calibration temperature and 5 K cooler (400 poses), and poses needed."""
    q_val = poses(99, VALIDATION_POSES)
    needed, warm, cool = None, float("nan"), float("nan")
    for count in POSE_LADDER:
        q = poses(count, count)
        reference, _ = measure(truth, q, count + 1)
        result = identify(nominal_for(model), q, reference, model=model)
        warm = validation_ratio(result.parameters, truth, q_val, 7, WARM_K)
        if needed is None and warm <= TARGET:
            needed = count
    cool = validation_ratio(result.parameters, truth, q_val, 8, 0.0)
    return warm, cool, needed


def compensation_rate(parameters: ParameterSet, records: np.ndarray) -> float:
    compensator = Compensator([2**24] * 6)
    active = ActiveModel.build(1, parameters)
    times = np.zeros(len(records), dtype=np.int64)
    hosts = np.zeros(len(records))
    best = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        for at in range(0, len(records), 50_000):
            window = slice(at, at + 50_000)
            compensator.batch(records[window], times[window], hosts[window], active)
        best = min(best, time.perf_counter() - start)
    return len(records) / best


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    for arcsec in (5.0, 10.0, 30.0):
        truth = with_errors(
            paper_truth(),
            seed=3,
            harmonics_arcsec=arcsec,
            compliance_urad_per_nm=COMPLIANCE,
            thermal=thermal_block(),
            excess_k=WARM_K,
        )
        print(
            f'harmonics {arcsec:g}" on every coefficient, +{WARM_K:g} K, '
            f"{COMPLIANCE:g} µrad/(N·m); "
            f"validation RMS / noise floor ({NOISE_MM * 1000:g} µm per coordinate):"
        )
        for model in MODELS:
            warm, cool, needed = model_figures(truth, model)
            count = f"{needed} poses" if needed else f"not within {TARGET}x at {POSE_LADDER[-1]}"
            print(
                f"  {model:<32} {warm:6.2f}x at +{WARM_K:g} K, {cool:6.2f}x 5 K cooler; "
                f"needs {count}"
            )
    rng = np.random.default_rng(5)
    records = np.zeros(1_000_000, dtype=SAMPLE_RECORD)
    records["counts"] = rng.integers(0, 2**24, (len(records), 6))
    every = with_errors(
        paper_truth(),
        seed=3,
        harmonics_arcsec=10.0,
        compliance_urad_per_nm=20.0,
        thermal=thermal_block(),
        excess_k=WARM_K,
    )
    plain, full = compensation_rate(paper_truth(), records), compensation_rate(every, records)
    print(
        f"real-time compensation (Compensator.batch, 50k-record reads): every block "
        f"{full / 1e6:.2f} M poses/s, plain DH {plain / 1e6:.2f} M poses/s "
        f"(ratio {plain / full:.2f}x)"
    )


if __name__ == "__main__":
    main()
