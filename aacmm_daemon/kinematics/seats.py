"""Fixed points (conical seats) and the calibrated distances between them, as one residual block.

Each seat is one unknown point X touched in many articulations: residuals P(q_i) - X, three per
touch, with X (three nuisance parameters per seat) identified with the arm. A distance (a bar
with a seat at each end) adds |X_a - X_b| - L: it refers to the seats' nuisance parameters,
which is why seats and distances live in one block. Without a distance nothing here carries a
length, so the overall scale is unobservable (identify refuses); with one it is fixed.

Weighting: rows are multiplied by unit / uncertainty, so that weighted residuals are in mm of
the observation set's most precise kind (see observation_set.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.artefacts import (
    DistanceObservation,
    FixedPointObservation,
    artefact_entries,
)
from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.forward import ForwardModel
from aacmm_daemon.kinematics.generic_artefacts import GENERIC_DISTANCE_PAIRS, generic_seats
from aacmm_daemon.kinematics.model_jacobian import model_jacobian
from aacmm_daemon.kinematics.observations import State
from aacmm_daemon.kinematics.parameters import ParameterSet
from aacmm_daemon.kinematics.statistics import axis_statistics, residual_statistics

DEFAULT_SEAT_MM = 0.005
"""Seating repeatability of a probe ball in a conical seat: a few µm."""
DEFAULT_LENGTH_MM = 0.001
"""Calibration uncertainty of a length bar of up to a metre."""


class FixedPoints:
    """Seats touched in many articulations, and calibrated lengths between pairs of them."""

    def __init__(
        self,
        points: Sequence[FixedPointObservation],
        distances: Sequence[DistanceObservation] = (),
        *,
        unit_mm: float = DEFAULT_SEAT_MM,
        seat_mm: float = DEFAULT_SEAT_MM,
        length_mm: float = DEFAULT_LENGTH_MM,
    ) -> None:
        self.points = tuple(points)
        self.distances = tuple(distances)
        if not self.points:
            raise CalibrationError("a fixed-point block needs at least one fixed point")
        ids = [p.id for p in self.points]
        unknown = [e for d in self.distances for e in d.between if e not in ids]
        if unknown:
            raise CalibrationError(
                f"distance to {unknown[0]!r}, which is not a fixed point of this set "
                f"(fixed points: {', '.join(ids)})"
            )
        self.kind = "fixed_points+distances" if self.distances else "fixed_points"
        self.nuisance_names = tuple(f"{i}.{axis}" for i in ids for axis in "xyz")
        self.q_deg = np.vstack([p.q_deg for p in self.points])
        self.q_rad = np.radians(self.q_deg)
        self.poses = self.q_deg.shape[0]
        self.equations = 3 * self.poses + len(self.distances)
        self._seat = np.concatenate([np.full(len(p.q_deg), k) for k, p in enumerate(self.points)])
        self._pairs = np.array(
            [[ids.index(a), ids.index(b)] for a, b in (d.between for d in self.distances)],
            dtype=int,
        ).reshape(-1, 2)
        self._lengths = np.array([d.effective_length_mm for d in self.distances])
        touch = np.array([unit_mm / (p.uncertainty_mm or seat_mm) for p in self.points])
        bar = np.array([unit_mm / (d.uncertainty_mm or length_mm) for d in self.distances])
        self._row_scale = np.concatenate([np.tile(touch[self._seat], 3), bar])
        rows = np.arange(3 * self.poses)
        self._own_index = (rows, 3 * np.tile(self._seat, 3) + rows // self.poses)

    def positions(self, nuisance: np.ndarray) -> np.ndarray:
        """(seats, 3) mm."""
        return np.asarray(nuisance, dtype=float).reshape(-1, 3)

    def errors(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        """(N, 3) mm: each touch's probe point minus its seat."""
        points = ForwardModel(parameters).points_rad(self.q_rad)
        return points - self.positions(nuisance)[self._seat]

    def length_errors(self, nuisance: np.ndarray) -> np.ndarray:
        """(D,) mm: seat-to-seat distance minus the calibrated length."""
        seats = self.positions(nuisance)
        span = seats[self._pairs[:, 0]] - seats[self._pairs[:, 1]]
        return np.linalg.norm(span, axis=1) - self._lengths

    def nuisance_start(self, parameters: ParameterSet) -> np.ndarray:
        """Each seat at the mean of its points: the seat's least-squares fit for a fixed arm."""
        points = ForwardModel(parameters).points_rad(self.q_rad)
        counts = np.bincount(self._seat)[:, None]
        sums = np.zeros((len(self.points), 3))
        np.add.at(sums, self._seat, points)
        return (sums / counts).reshape(-1)

    def linearise(
        self, parameters: ParameterSet, nuisance: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        seats = self.positions(nuisance)
        points, jac = model_jacobian(parameters, self.q_rad)
        touches = (points - seats[self._seat].T).reshape(-1)
        arm = np.zeros((self.equations, jac.shape[0]))
        arm[: 3 * self.poses] = jac.reshape(jac.shape[0], -1).T
        own = np.zeros((self.equations, seats.size))
        own[self._own_index] = -1.0
        span = seats[self._pairs[:, 0]] - seats[self._pairs[:, 1]]
        length = np.linalg.norm(span, axis=1)
        direction = span / length[:, None]
        for k, (a, b) in enumerate(self._pairs):
            own[3 * self.poses + k, 3 * a : 3 * a + 3] = direction[k]
            own[3 * self.poses + k, 3 * b : 3 * b + 3] = -direction[k]
        residuals = np.concatenate([touches, length - self._lengths])
        scale = self._row_scale
        return residuals * scale, arm * scale[:, None], own * scale[:, None]

    def residuals(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        touches = self.errors(parameters, nuisance).T.reshape(-1)
        return np.concatenate([touches, self.length_errors(nuisance)]) * self._row_scale

    def generic_jacobian(
        self, parameters: ParameterSet
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        generic = generic_seats(parameters)
        ids = [f"generic-seat-{k}" for k in range(len(generic.q_deg))]
        points = [FixedPointObservation(i, q) for i, q in zip(ids, generic.q_deg, strict=True)]
        seats = generic.positions_mm
        distances = [
            DistanceObservation((ids[a], ids[b]), float(np.linalg.norm(seats[a] - seats[b])))
            for a, b in (GENERIC_DISTANCE_PAIRS if self.distances else ())
        ]
        nuisance = seats.reshape(-1)
        block = FixedPoints(points, distances, unit_mm=1.0, seat_mm=1.0, length_mm=1.0)
        _, arm, own = block.linearise(parameters, nuisance)
        return arm, own, nuisance

    def point_errors(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        return self.errors(parameters, nuisance)

    def _per_seat(self, before: np.ndarray, after: np.ndarray) -> list[dict[str, Any]]:
        radial = [np.linalg.norm(e, axis=1) for e in (before, after)]
        return [
            {
                "id": point.id,
                "poses": int(np.count_nonzero(self._seat == k)),
                "max_radial_mm_before": float(radial[0][self._seat == k].max()),
                "max_radial_mm_after": float(radial[1][self._seat == k].max()),
                "rms_radial_mm_after": float(np.sqrt(np.mean(radial[1][self._seat == k] ** 2))),
            }
            for k, point in enumerate(self.points)
        ]

    def statistics(self, before: State, after: State) -> dict[str, dict[str, Any]]:
        errors = [self.errors(*before), self.errors(*after)]
        sections: dict[str, dict[str, Any]] = {
            "fixed_points": {
                "seats": len(self.points),
                "poses": self.poses,
                "before": residual_statistics(errors[0]),
                "after": residual_statistics(errors[1]),
                "per_seat": self._per_seat(*errors),
            }
        }
        if self.distances:
            lengths = [self.length_errors(before[1]), self.length_errors(after[1])]
            sections["distances"] = {
                "count": len(self.distances),
                "before": axis_statistics(lengths[0]),
                "after": axis_statistics(lengths[1]),
                "items": [
                    {
                        "between": list(d.between),
                        "length_mm": d.length_mm,
                        "error_mm_before": float(lengths[0][k]),
                        "error_mm_after": float(lengths[1][k]),
                    }
                    for k, d in enumerate(self.distances)
                ],
            }
        return sections

    def artefacts(self, nuisance: np.ndarray, uncertainty: np.ndarray | None) -> list[dict]:
        return artefact_entries("fixed_point", [a.id for a in self.points], nuisance, uncertainty)
