"""ASME B89.4.22 single-point articulation test (SPAT): one cone seat, many articulations.

A perfect arm reports the same point whatever the articulation, so the scatter of the points
is the test result. Which figure belongs to which convention:

- `max_radial_mm` — ASME B89.4.22 δ_max: the largest 3-D distance of a point from the mean point.
- `two_sigma_radial_mm` — ASME B89.4.22 2s_SPAT = 2·sqrt(Σ δ_i² / (n − 1)), δ_i the 3-D distance
  of point i from the mean point.
- `half_range_mm` — (max − min)/2 per axis: the "single-point repeatability" that arm makers'
  SPAT routines print (and the figure of our CLI contract); no standard defines it.
- `two_sigma_mm` — twice the per-axis sample standard deviation (ddof = 1), the per-axis
  counterpart of 2s_SPAT, also an arm-maker convention.
- `max_span_mm` — the largest distance between two of the points (the 3-D range).
- `range_mm` — max − min per axis (2 × half range): the "SPAT range" of spec sheets.
- `two_delta_max_mm` — 2 δ_max, the spec sheets' "SPAT 2δmax" (twice `max_radial_mm`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from aacmm_daemon.verification.inputs import (
    as_points,
    max_pairwise_distance,
    two_sigma,
    vector,
    xyz,
)

SPAT_MINIMUM_POINTS = 3


@dataclass(frozen=True)
class SpatResult:
    """All figures in mm; see the module docstring for which standard each comes from."""

    count: int
    mean_mm: tuple[float, float, float]
    half_range_mm: tuple[float, float, float]
    two_sigma_mm: tuple[float, float, float]
    max_radial_mm: float
    two_sigma_radial_mm: float
    max_span_mm: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "test": "spat",
            "standard": "ASME B89.4.22 single-point articulation test",
            "count": self.count,
            "mean_mm": xyz(self.mean_mm),
            "half_range_mm": xyz(self.half_range_mm),
            "range_mm": xyz(tuple(2.0 * h for h in self.half_range_mm)),
            "two_sigma_mm": xyz(self.two_sigma_mm),
            "max_radial_mm": self.max_radial_mm,
            "two_delta_max_mm": 2.0 * self.max_radial_mm,
            "two_sigma_radial_mm": self.two_sigma_radial_mm,
            "max_span_mm": self.max_span_mm,
        }


def spat(points_mm: np.ndarray | Sequence[Sequence[float]]) -> SpatResult:
    """SPAT figures of (N, 3) points measured in one cone seat in N articulations."""
    points = as_points(points_mm, SPAT_MINIMUM_POINTS, "the single-point articulation test")
    mean = points.mean(axis=0)
    radial = np.linalg.norm(points - mean, axis=1)
    return SpatResult(
        count=int(points.shape[0]),
        mean_mm=vector(mean),
        half_range_mm=vector((points.max(axis=0) - points.min(axis=0)) / 2.0),
        two_sigma_mm=vector(2.0 * points.std(axis=0, ddof=1)),
        max_radial_mm=float(radial.max()),
        two_sigma_radial_mm=two_sigma(radial),
        max_span_mm=max_pairwise_distance(points),
    )
