"""Artefacts touched by the arm and the poses that touch them; the observation-set JSON."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.inverse import InverseKinematicsError
from aacmm_daemon.kinematics.parameters import JOINTS


def frozen_poses(q_deg: np.ndarray) -> np.ndarray:
    q = np.array(q_deg, dtype=float).reshape(-1, JOINTS)
    q.setflags(write=False)
    return q


def as_point(value: Sequence[float], what: str) -> tuple[float, float, float]:
    vector = np.asarray(value, dtype=float)
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise InverseKinematicsError(f"{what} must be a finite [x, y, z] in mm, got {value!r}")
    x, y, z = (float(v) for v in vector)
    return x, y, z


def as_unit(value: Sequence[float], what: str) -> np.ndarray:
    vector = np.array(as_point(value, what))
    length = np.linalg.norm(vector)
    if length == 0.0:
        raise InverseKinematicsError(f"{what} must be a non-zero direction")
    return vector / length


@dataclass(frozen=True, eq=False)
class FixedPoint:
    """A conical seat at `position_mm` (the truth: unknown to calibration) and its poses."""

    id: str
    position_mm: tuple[float, float, float]
    q_deg: np.ndarray

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "q_deg": self.q_deg.tolist()}


@dataclass(frozen=True, eq=False)
class LengthBar:
    """A calibrated bar with a seat at each end; `length_mm` is its calibrated (= true) length."""

    id: str
    length_mm: float
    start: FixedPoint
    end: FixedPoint

    def to_json(self) -> dict[str, Any]:
        return {"between": [self.start.id, self.end.id], "length_mm": self.length_mm}


@dataclass(frozen=True, eq=False)
class SphereTouches:
    """Poses that put the probe-ball centre on a sphere around an unknown centre."""

    id: str
    center_mm: tuple[float, float, float]
    diameter_mm: float
    ball_diameter_mm: float
    q_deg: np.ndarray

    @property
    def center_radius_mm(self) -> float:
        """Where the ball centres lie: sphere radius plus ball radius (probed from outside)."""
        return (self.diameter_mm + self.ball_diameter_mm) / 2.0

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "center_radius_mm": self.center_radius_mm,
            "q_deg": self.q_deg.tolist(),
        }


@dataclass(frozen=True, eq=False)
class Scenario:
    """Artefacts and their poses, in the order the emulator plays them and the JSON lists them."""

    name: str
    fixed_points: tuple[FixedPoint, ...] = ()
    bars: tuple[LengthBar, ...] = ()
    spheres: tuple[SphereTouches, ...] = ()
    notes: dict[str, Any] = field(default_factory=dict)

    def seats(self) -> tuple[FixedPoint, ...]:
        """Every fixed point: the free-standing cones, then each bar's two ends."""
        return self.fixed_points + tuple(p for bar in self.bars for p in (bar.start, bar.end))

    def poses(self) -> np.ndarray:
        """(N, 6) degrees, seats first then spheres: the list to give `EmulatedArm.play_poses`."""
        blocks = [p.q_deg for p in self.seats()] + [s.q_deg for s in self.spheres]
        return np.vstack(blocks) if blocks else np.empty((0, JOINTS))

    def to_observation_set(self) -> dict[str, Any]:
        """The observation-set JSON of docs/interfaces.md (only the non-empty lists)."""
        document: dict[str, Any] = {}
        if self.seats():
            document["fixed_points"] = [p.to_json() for p in self.seats()]
        if self.bars:
            document["distances"] = [bar.to_json() for bar in self.bars]
        if self.spheres:
            document["spheres"] = [s.to_json() for s in self.spheres]
        return document

    def __add__(self, other: Scenario) -> Scenario:
        return Scenario(
            f"{self.name} + {other.name}",
            self.fixed_points + other.fixed_points,
            self.bars + other.bars,
            self.spheres + other.spheres,
            {**self.notes, **other.notes},
        )
