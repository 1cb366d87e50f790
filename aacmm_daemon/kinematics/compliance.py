"""Joint compliance: each joint turns by k_j M_j under the gravity moment of its outboard links.

M_j is computed on the undeflected chain (the deflections are micro-radians, so the moment
they change is a part in 10^4 of a part in 10^4) in two walks over the joints that need no
base-frame rotation matrices: gravity is carried forward into each joint's frame, and the
mass-weighted position of everything outboard (links as point masses at the midpoints of their
DH origins, the probe mass at the tip) backward, exactly as forward.py carries the probe tip.
About 25 flops per joint and pose; see error_model.py for the physics and the names.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from aacmm_daemon.kinematics.error_model import GRAVITY_M_S2, JOINTS, Compliance

URAD = 1e-6
_KG_MM_TO_KG_M = 1e-3


class GravityModel:
    """The compliance block compiled against a chain's constants (mm, radians)."""

    def __init__(
        self,
        compliance: Compliance,
        a: Sequence[float],
        d: Sequence[float],
        ca: Sequence[float],
        sa: Sequence[float],
        probe: Sequence[float],
    ) -> None:
        self.k_rad = np.asarray(compliance.k_urad_per_nm, dtype=float) * URAD
        self._k = self.k_rad.tolist()
        self._a, self._d, self._ca, self._sa = list(a), list(d), list(ca), list(sa)
        self._probe = tuple(probe)
        masses = list(compliance.masses_kg)
        self._probe_mass = compliance.probe_mass_kg
        # Mass outboard of link j (links j+1..6 and the probe), and link j's own.
        self._outboard = [sum(masses[j + 1 :]) + compliance.probe_mass_kg for j in range(JOINTS)]
        self._masses = masses
        self._gravity = tuple(compliance.gravity)

    def moments(self, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
        """(6, m) N·m about each joint's axis, from (6, m) cos/sin of the chain's angles."""
        m = cos.shape[1]
        gx, gy, gz = (np.full(m, v) for v in self._gravity)
        local = []
        for i in range(JOINTS):
            local.append((gx, gy))
            c, s, ca, sa = cos[i], sin[i], self._ca[i], self._sa[i]
            rx = c * gx + s * gy
            ry = c * gy - s * gx
            gx, gy, gz = rx, ca * ry + sa * gz, ca * gz - sa * ry
        px, py, pz = self._probe
        wx, wy, wz = (np.full(m, self._probe_mass * v) for v in (px, py, pz))
        result = np.empty((JOINTS, m))
        for i in range(JOINTS - 1, -1, -1):
            c, s, ca, sa = cos[i], sin[i], self._ca[i], self._sa[i]
            vy = ca * wy - sa * wz
            vz = sa * wy + ca * wz
            lever = self._outboard[i] + 0.5 * self._masses[i]
            ux = wx + lever * self._a[i]
            wx = c * ux - s * vy
            wy = s * ux + c * vy
            wz = vz + lever * self._d[i]
            lx, ly = local[i]
            result[i] = wx * ly - wy * lx
        result *= GRAVITY_M_S2 * _KG_MM_TO_KG_M
        return result

    def deflections_one(self, phi: list[float]) -> list[float]:
        """The same for one pose in pure Python, from the chain's angles (theta included)."""
        cos, sin = [math.cos(v) for v in phi], [math.sin(v) for v in phi]
        gx, gy, gz = self._gravity
        local = []
        for i in range(JOINTS):
            local.append((gx, gy))
            c, s, ca, sa = cos[i], sin[i], self._ca[i], self._sa[i]
            rx, ry = c * gx + s * gy, c * gy - s * gx
            gx, gy, gz = rx, ca * ry + sa * gz, ca * gz - sa * ry
        wx, wy, wz = (self._probe_mass * v for v in self._probe)
        out = [0.0] * JOINTS
        scale = GRAVITY_M_S2 * _KG_MM_TO_KG_M
        for i in range(JOINTS - 1, -1, -1):
            c, s, ca, sa = cos[i], sin[i], self._ca[i], self._sa[i]
            vy, vz = ca * wy - sa * wz, sa * wy + ca * wz
            lever = self._outboard[i] + 0.5 * self._masses[i]
            ux = wx + lever * self._a[i]
            wx, wy, wz = c * ux - s * vy, s * ux + c * vy, vz + lever * self._d[i]
            lx, ly = local[i]
            out[i] = (wx * ly - wy * lx) * scale * self._k[i]
        return out

    def deflections(self, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
        """(6, m) radians each joint turns by under gravity."""
        return self.moments(cos, sin) * self.k_rad[:, None]
