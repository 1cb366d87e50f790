"""Articulated location test (ISO 10360-12 L_Dia.5x5:Art): one sphere, several articulations.

The same test sphere is measured several times (the standard: 5 times with 5 points), each
time with the arm in a different articulation but probing the same points in the same probe
direction. Each point set gets its own least-squares sphere; a perfect arm puts every centre on
the same spot, so the scatter of the centres is the articulation error. What is computed:

- `l_dia_mm` — the diameter of the smallest sphere that contains all the centres. This is our
  reading of the ISO "location value given as a diameter" (the same construction as L_Dia in
  ISO 10360-5 for multi-stylus probing); it is the figure compared with L_Dia,MPE.
- `center_range_mm` — the range (max − min) of the centre coordinates per axis, the older
  ISO 10360-5:2000 location-error convention, reported for comparison.
- `max_center_distance_mm` — the largest distance D between two centres; by Jung's theorem
  D <= l_dia <= D·sqrt(3/2).
- `max_from_mean_mm` — the largest distance of a centre from the mean centre.

With `center_radius_mm` (sphere radius + probe-ball radius) each fit holds the radius at that
value and only the centre is fitted: that is steadier with 5 points on a cap. Without it the
radius is free, as in the standard.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np

from aacmm_daemon.verification.inputs import (
    VerificationError,
    max_pairwise_distance,
    positive,
    vector,
    xyz,
)
from aacmm_daemon.verification.sphere import FIT_MINIMUM_POINTS, fit_sphere

MAX_ARTICULATIONS = 30  # the exact enclosing-sphere search visits every subset of <= 4 centres


@dataclass(frozen=True)
class ArticulatedLocationResult:
    """Centres in mm (one per articulation) and their spread; see the module docstring."""

    centers_mm: tuple[tuple[float, float, float], ...]
    radii_mm: tuple[float, ...]
    points_per_articulation: tuple[int, ...]
    center_radius_mm: float | None
    l_dia_mm: float
    center_range_mm: tuple[float, float, float]
    max_center_distance_mm: float
    max_from_mean_mm: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "test": "articulated_location",
            "standard": "ISO 10360-12 L_Dia (articulated location)",
            "count": len(self.centers_mm),
            "points_per_articulation": list(self.points_per_articulation),
            "centers_mm": [xyz(c) for c in self.centers_mm],
            "radii_mm": list(self.radii_mm),
            "center_radius_mm": self.center_radius_mm,
            "radius": "fitted" if self.center_radius_mm is None else "held",
            "l_dia_mm": self.l_dia_mm,
            "center_range_mm": xyz(self.center_range_mm),
            "max_center_distance_mm": self.max_center_distance_mm,
            "max_from_mean_mm": self.max_from_mean_mm,
        }


def _circumsphere(points: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Smallest sphere through all of 1-4 points (its centre lies in their affine hull)."""
    origin = points[0]
    edges = points[1:] - origin
    if edges.shape[0] == 0:
        return origin, 0.0
    gram = edges @ edges.T
    if np.linalg.cond(gram) > 1e12:
        return None
    weights = np.linalg.solve(2.0 * gram, np.diag(gram))
    offset = weights @ edges
    return origin + offset, float(np.linalg.norm(offset))


def enclosing_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Exact smallest enclosing sphere of a few points: the best circumsphere of <= 4 of them."""
    mean = points.mean(axis=0)
    centred = points - mean
    tolerance = 1e-9 * float(np.linalg.norm(centred, axis=1).max())
    best: tuple[np.ndarray, float] | None = None
    for size in range(1, min(4, points.shape[0]) + 1):
        for subset in combinations(range(points.shape[0]), size):
            candidate = _circumsphere(centred[list(subset)])
            if candidate is None or (best is not None and candidate[1] >= best[1]):
                continue
            centre, radius = candidate
            if np.all(np.linalg.norm(centred - centre, axis=1) <= radius + tolerance):
                best = candidate
    if best is None:
        raise VerificationError("could not find the sphere enclosing the centres")
    return mean + best[0], best[1]


def articulated_location(
    point_sets_mm: Sequence[np.ndarray | Sequence[Sequence[float]]],
    *,
    center_radius_mm: float | None = None,
    minimum_points: int = FIT_MINIMUM_POINTS,
) -> ArticulatedLocationResult:
    """L_Dia from one (n_i, 3) set of probe-ball centres per articulation (at least two sets)."""
    if isinstance(point_sets_mm, np.ndarray) and point_sets_mm.ndim == 2:
        raise VerificationError("give one point set per articulation (a list of (n, 3) arrays)")
    sets = list(point_sets_mm)
    if not 2 <= len(sets) <= MAX_ARTICULATIONS:
        raise VerificationError(
            f"the articulated location test needs 2 to {MAX_ARTICULATIONS} articulations "
            f"(the standard uses 5), got {len(sets)}"
        )
    radius = None if center_radius_mm is None else positive(center_radius_mm, "the centre radius")
    centres, radii, sizes = [], [], []
    for index, points in enumerate(sets, start=1):
        if len(points) < minimum_points:
            raise VerificationError(
                f"articulation {index}: needs at least {minimum_points} points, got {len(points)}"
            )
        try:
            fit = fit_sphere(points, radius_mm=radius)
        except VerificationError as exc:
            raise VerificationError(f"articulation {index}: {exc}") from None
        centres.append(fit.center_mm)
        radii.append(fit.radius_mm)
        sizes.append(len(points))
    array = np.array(centres)
    _, enclosing_radius = enclosing_sphere(array)
    mean = array.mean(axis=0)
    return ArticulatedLocationResult(
        centers_mm=tuple(centres),
        radii_mm=tuple(radii),
        points_per_articulation=tuple(sizes),
        center_radius_mm=radius,
        l_dia_mm=2.0 * enclosing_radius,
        center_range_mm=vector(array.max(axis=0) - array.min(axis=0)),
        max_center_distance_mm=max_pairwise_distance(array),
        max_from_mean_mm=float(np.linalg.norm(array - mean, axis=1).max()),
    )
