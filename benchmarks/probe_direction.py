"""What the probe direction (`ijk`) costs beside the probe point it comes with.

Run: ``python benchmarks/probe_direction.py``. Times the batched and the one-pose paths of
`AxisModel` (the direction) against those of `ForwardModel` (the point) on the same poses, in
the same process; the ratio is what `ijk` adds to compensation.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from aacmm_daemon.kinematics import ForwardModel, paper_truth
from aacmm_daemon.kinematics.probe_axis import AxisModel


def best_of(function: Callable[[], object], repeats: int, rounds: int = 5) -> float:
    """Seconds per call, the best of `rounds` rounds (the least disturbed by other load)."""
    best = float("inf")
    for _ in range(rounds):
        started = time.perf_counter()
        for _ in range(repeats):
            function()
        best = min(best, (time.perf_counter() - started) / repeats)
    return best


def main() -> None:
    parameters = paper_truth()
    points, directions = ForwardModel(parameters), AxisModel(parameters)
    rng = np.random.default_rng(11)
    print("batch   point (us)   ijk (us)   ratio ijk/point")
    for n in (64, 512, 4096):
        q = rng.uniform(-np.pi, np.pi, size=(n, 6))
        point = best_of(lambda q=q: points.points_rad(q), 200)
        ijk = best_of(lambda q=q: directions.ijk_rad(q), 200)
        print(f"{n:5d}   {point * 1e6:10.1f}   {ijk * 1e6:8.1f}   {ijk / point:6.2f}")
    pose = rng.uniform(-180.0, 180.0, size=6).tolist()
    point = best_of(lambda: points.point_deg(pose), 20000)
    ijk = best_of(lambda: directions.ijk_deg(pose), 20000)
    print(f"one pose {point * 1e6:8.2f}   {ijk * 1e6:8.2f}   {ijk / point:6.2f}")


if __name__ == "__main__":
    main()
