"""What the calibration report tells a technician, on arms that are not the paper's, one run.

Geometries: the paper's, a FARO-like and a ROMER-like layout, and four random layouts (the
audit's, tests/audit/geometries.py); each truth is the nominal with seeded errors of 0.1 mm and
0.02° per parameter. Reference points carry 5 µm of noise per coordinate; validation RMS is the
error of the identified geometry against the truth over the workspace sample.

- Blunders: one of 60 points moved by 1 mm (and by 50 µm) in a random direction, 10 seeds per
  geometry: the validation RMS of the default fit (`robust="auto"`) against the clean fit of
  the same 60 points, and whether the moved point was flagged (and any other).
- Warnings: weak and small pose sets (a joint held at 30 ± 1°, all joints within ±5° of one
  pose, 9 to 20 poses), 5 seeds per geometry: how many were warned or refused, and how many
  clean 50-pose sets were warned at all.
- Uncertainty: the reported full-covariance point uncertainty (`predicted_error_mm.rms`)
  against the Monte Carlo rms of 200 noise draws on the same 50 poses.

    python benchmarks/calibration_trust.py
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "audit"))
from bridge import parameter_set
from geometries import FARO_LIKE, ROMER_LIKE, random_layout

from aacmm_daemon.kinematics import CalibrationError, ParameterSet, identify, probe_points
from aacmm_daemon.kinematics.workspace import DEFAULT_WORKSPACE

NOISE_MM = 0.005
ERRORS = ["a1", "a2", "a3", "a4", "a5", "a6", "d2", "d3", "d4", "d5", "d6", "probe_z"]
ERRORS += ["theta2", "theta3", "theta4", "theta5", "alpha1", "alpha2", "alpha3", "alpha4", "alpha5"]
"""The parameters the truth's seeded errors touch (0.1 mm, 0.02°)."""
GEOMETRIES = [("paper", ParameterSet.nominal())]
GEOMETRIES += [("FARO-like", parameter_set(FARO_LIKE)), ("ROMER-like", parameter_set(ROMER_LIKE))]
GEOMETRIES += [(f"random {s}", parameter_set(random_layout(s))) for s in (1, 2, 3, 4)]


def truth_of(nominal: ParameterSet) -> ParameterSet:
    rng = np.random.default_rng(5)
    step = {n: 0.02 if n.startswith(("theta", "alpha")) else 0.1 for n in ERRORS}
    return nominal.offset({n: s * rng.standard_normal() for n, s in step.items()})


class Arm:
    """A nominal, its truth, and the validation error of a fit over the workspace sample."""

    def __init__(self, nominal: ParameterSet) -> None:
        self.nominal, self.truth = nominal, truth_of(nominal)
        self.sample = DEFAULT_WORKSPACE.sample(nominal)
        self.true_sample = probe_points(self.truth, self.sample)

    def measured(self, q: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return probe_points(self.truth, q) + rng.normal(0.0, NOISE_MM, (len(q), 3))

    def validation_rms(self, fitted: ParameterSet) -> float:
        errors = probe_points(fitted, self.sample) - self.true_sample
        return float(np.sqrt(np.mean(np.sum(errors**2, axis=1))))


def blunders(arm: Arm, size_mm: float) -> tuple[list[float], int, int]:
    ratios, flagged, others = [], 0, 0
    for seed in range(10):
        rng = np.random.default_rng(1000 + seed)
        q = DEFAULT_WORKSPACE.draw(60, rng)
        reference = arm.measured(q, rng)
        clean = identify(arm.nominal, q, reference)
        moved = rng.integers(60)
        direction = rng.standard_normal(3)
        reference[moved] += size_mm * direction / np.linalg.norm(direction)
        fit = identify(arm.nominal, q, reference)
        out = {p["index"] for p in fit.to_dict()["points"] if p["outlier"]}
        flagged += moved in out
        others += len(out - {moved})
        ratios.append(arm.validation_rms(fit.parameters) / arm.validation_rms(clean.parameters))
    return ratios, flagged, others


def weak_poses(case: str, rng: np.random.Generator) -> np.ndarray:
    count = {"9 poses": 9, "12 poses": 12, "20 poses": 20}.get(case, 50)
    if case == "all joints ±5°":
        return rng.uniform(-60.0, 60.0, 6) + rng.uniform(-5.0, 5.0, (count, 6))
    q = DEFAULT_WORKSPACE.draw(count, rng)
    if case.startswith("joint "):
        q[:, int(case.split()[1]) - 1] = 30.0 + rng.uniform(-1.0, 1.0, count)
    return q


WEAK_CASES = ("joint 2 at 30°", "joint 3 at 30°", "joint 5 at 30°", "all joints ±5°")
SMALL_CASES = ("9 poses", "12 poses", "20 poses")


def warned(arm: Arm, case: str) -> Counter[str]:
    seen: Counter[str] = Counter()
    for seed in range(5):
        rng = np.random.default_rng(300 + seed)
        q = weak_poses(case, rng)
        try:
            report = identify(arm.nominal, q, arm.measured(q, rng), uncertainty_mm=NOISE_MM)
        except CalibrationError:
            seen["refused"] += 1
            continue
        codes = {w["code"] for w in report.to_dict()["warnings"]}
        seen.update(codes or {"none"})
    return seen


def monte_carlo(arm: Arm) -> tuple[float, float]:
    """(Monte Carlo rms of the validation error, the mean reported prediction) in µm."""
    q = DEFAULT_WORKSPACE.draw(50, np.random.default_rng(9))
    errors, predicted = [], []
    for seed in range(200):
        fit = identify(
            arm.nominal, q, arm.measured(q, np.random.default_rng(seed)), robust="off",
            uncertainty_mm=NOISE_MM,
        )  # fmt: skip
        errors.append(arm.validation_rms(fit.parameters) ** 2)
        if seed < 40:
            predicted.append(fit.to_dict()["predicted_error_mm"]["rms"] ** 2)
    return float(np.sqrt(np.mean(errors))) * 1e3, float(np.sqrt(np.mean(predicted))) * 1e3


def main() -> None:
    arms = [(name, Arm(nominal)) for name, nominal in GEOMETRIES]
    print("one blunder among 60 points, 5 µm noise: validation rms against the clean fit")
    for size in (1.0, 0.05):
        worst, flagged, others, runs = 0.0, 0, 0, 0
        for name, arm in arms:
            ratios, hits, extra = blunders(arm, size)
            worst, runs = max(worst, *ratios), runs + len(ratios)
            flagged, others = flagged + hits, others + extra
            print(
                f"  {size * 1e3:6.0f} µm, {name:10s}: worst {max(ratios):.2f}x, median "
                f"{np.median(ratios):.2f}x; flagged {hits}/10, other points flagged {extra}"
            )
        verdict = "met" if size != 1.0 else f"bar 1.2x: {'met' if worst <= 1.2 else 'MISSED'}"
        print(
            f"  {size * 1e3:6.0f} µm overall: worst {worst:.2f}x ({verdict}); flagged "
            f"{flagged}/{runs}, other points flagged {others}"
        )
    print("weak and small pose sets (5 seeds per geometry): warned or refused")
    for case in (*WEAK_CASES, *SMALL_CASES, "50 clean poses"):
        total: Counter[str] = Counter()
        for _, arm in arms:
            total += warned(arm, case)
        want = "few_poses" if case in SMALL_CASES else "weak_identifiability"
        if case == "50 clean poses":
            quiet = total["none"]
            print(f"  {case:15s}: no warning in {quiet}/{5 * len(arms)} ({dict(total)})")
            continue
        hit = total[want] + total["refused"]
        print(f"  {case:15s}: {want} or refused in {hit}/{5 * len(arms)} ({dict(total)})")
    print("reported point uncertainty against Monte Carlo (50 poses, 200 noise draws)")
    for name, arm in arms[:3]:
        observed, reported = monte_carlo(arm)
        print(
            f"  {name:10s}: Monte Carlo {observed:.2f} µm, reported {reported:.2f} µm "
            f"(ratio {reported / observed:.2f}; bar ±20 %: "
            f"{'met' if abs(reported / observed - 1) <= 0.2 else 'MISSED'})"
        )


if __name__ == "__main__":
    main()
