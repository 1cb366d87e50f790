"""I++ coordinate systems: the chain MachineCsy -> MoveableMachineCsy -> MultipleArmCsy ->
PartCsy, each link set by SetCsyTransformation(Csy, X0, Y0, Z0, Theta, Psi, Phi).

Following the spec (6.3.3) and NIST's reading of it: M = R(Phi) R(Theta) R(Psi), with R(Psi)
and R(Phi) rotations about z and R(Theta) about x, and a point p of the parent system is
M p + (X0, Y0, Z0) in the child, whose origin therefore lies at -M^T X0 in the parent. Angles
are degrees; Theta must lie in 0..180, Psi and Phi are kept modulo 360.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CHAIN = ("MoveableMachineCsy", "MultipleArmCsy", "PartCsy")
SELECTABLE = ("MachineCsy", *CHAIN)
UNSUPPORTED = ("JogDisplayCsy", "JogMoveCsy", "SensorCsy", "RotaryTableCsy")


@dataclass(frozen=True, slots=True)
class Transform:
    x0: float = 0.0
    y0: float = 0.0
    z0: float = 0.0
    theta: float = 0.0
    psi: float = 0.0
    phi: float = 0.0

    @classmethod
    def make(
        cls, x0: float, y0: float, z0: float, theta: float, psi: float, phi: float
    ) -> Transform:
        """ValueError when Theta is outside 0..180 degrees."""
        if not 0.0 <= theta <= 180.0:
            raise ValueError(f"Theta {theta} is outside 0..180 degrees")
        return cls(x0, y0, z0, theta, psi % 360.0, phi % 360.0)

    def matrix(self) -> np.ndarray:
        t, p, f = (math.radians(v) for v in (self.theta, self.psi, self.phi))
        c1, s1, c2, s2, c3, s3 = (
            math.cos(t),
            math.sin(t),
            math.cos(p),
            math.sin(p),
            math.cos(f),
            math.sin(f),
        )
        return np.array(
            [
                [c2 * c3 - c1 * s2 * s3, s2 * c3 + c1 * c2 * s3, s1 * s3],
                [-c2 * s3 - c1 * s2 * c3, -s2 * s3 + c1 * c2 * c3, s1 * c3],
                [s1 * s2, -s1 * c2, c1],
            ]
        )

    def values(self) -> tuple[float, ...]:
        return (self.x0, self.y0, self.z0, self.theta, self.psi, self.phi)


class CoordinateSystems:
    """One connection's selected system and the transforms of the chain (kept across
    EndSession/StartSession, as the spec asks)."""

    def __init__(self) -> None:
        self.selected = "MachineCsy"
        self.transforms: dict[str, Transform] = dict.fromkeys(CHAIN, Transform())
        self._cache: tuple[np.ndarray, np.ndarray] | None = None

    def select(self, name: str) -> None:
        self.selected = name
        self._cache = None

    def set(self, name: str, transform: Transform) -> None:
        self.transforms[name] = transform
        self._cache = None

    def _composed(self) -> tuple[np.ndarray, np.ndarray]:
        if self._cache is None:
            rotation, offset = np.eye(3), np.zeros(3)
            if self.selected != "MachineCsy":
                for name in CHAIN[: CHAIN.index(self.selected) + 1]:
                    t = self.transforms[name]
                    m = t.matrix()
                    rotation, offset = m @ rotation, m @ offset + np.array(t.values()[:3])
            self._cache = rotation, offset
        return self._cache

    def point(self, xyz: tuple[float, float, float]) -> tuple[float, float, float]:
        """Machine coordinates -> the selected system."""
        rotation, offset = self._composed()
        x, y, z = (rotation @ np.asarray(xyz) + offset).tolist()
        return x, y, z

    def direction(self, ijk: tuple[float, float, float]) -> tuple[float, float, float]:
        rotation, _ = self._composed()
        i, j, k = (rotation @ np.asarray(ijk)).tolist()
        return i, j, k
