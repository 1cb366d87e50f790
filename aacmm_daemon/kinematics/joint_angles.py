"""The angles the chain actually turns through: encoder reading, harmonics, gravity deflection.

Forward kinematics and the Jacobian share this: with no harmonics and no compliance it is the
plain phi = q + theta of the DH model, computed as before.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from aacmm_daemon.kinematics.compliance import GravityModel
from aacmm_daemon.kinematics.harmonics import (
    SMALL_RAD,
    basis,
    coefficients_rad,
    correction,
    correction_one,
    largest_rad,
    small_turn,
)
from aacmm_daemon.kinematics.parameters import ParameterSet


def _turned(cos: np.ndarray, sin: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, ...]:
    if float(np.abs(delta).max(initial=0.0)) < SMALL_RAD:
        return small_turn(cos, sin, delta)
    phi = np.arctan2(sin, cos) + delta
    return np.cos(phi), np.sin(phi)


class JointAngles:
    """Harmonics and compliance of one parameter set, compiled; `active` is False for plain DH."""

    def __init__(
        self,
        parameters: ParameterSet,
        a: Sequence[float],
        d: Sequence[float],
        ca: Sequence[float],
        sa: Sequence[float],
        probe: Sequence[float],
    ) -> None:
        self.theta = np.radians(np.asarray(parameters.theta_deg))
        self._theta = self.theta.tolist()
        self._c_theta, self._s_theta = np.cos(self.theta)[:, None], np.sin(self.theta)[:, None]
        self.harmonics = coefficients_rad(parameters.terms.harmonics)
        self._harmonic_block = parameters.terms.harmonics is not None
        self._rows = None if self.harmonics is None else self.harmonics.tolist()
        self._small = largest_rad(self.harmonics) < SMALL_RAD
        compliance = parameters.terms.compliance
        self.gravity = None if compliance is None else GravityModel(compliance, a, d, ca, sa, probe)
        self._bending = self.gravity is not None and bool(np.any(self.gravity.k_rad))
        self.active = self.harmonics is not None or self._bending

    def _true(self, q_t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """cos/sin of q_true + theta, and the harmonic correction (None without harmonics)."""
        if self.harmonics is None:
            phi = q_t + self.theta[:, None]
            return np.cos(phi), np.sin(phi), None
        cq, sq = np.cos(q_t), np.sin(q_t)
        delta = correction(self.harmonics, cq, sq)
        if not self._small:
            phi = q_t + delta + self.theta[:, None]
            return np.cos(phi), np.sin(phi), delta
        cos = cq * self._c_theta
        cos -= sq * self._s_theta
        sq *= self._c_theta
        sq += cq * self._s_theta
        return (*small_turn(cos, sq, delta), delta)

    def cos_sin(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(6, m) cos and sin of the angles turned, from (m, 6) encoder angles in radians."""
        cos, sin, _ = self._true(q.T)
        if self._bending and self.gravity is not None:
            cos, sin = _turned(cos, sin, self.gravity.deflections(cos, sin))
        return cos, sin

    def details(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """For the Jacobian: (m, 6) angles turned without theta, the (4, 6, m) harmonic basis,
        and the (6, m) gravity moments (N·m); the last two None without their block."""
        q_t = q.T
        cos, sin, delta = self._true(q_t)
        turned = q_t if delta is None else q_t + delta
        moments = None
        if self.gravity is not None:
            moments = self.gravity.moments(cos, sin)
            turned = turned + moments * self.gravity.k_rad[:, None]
        harmonic = basis(np.cos(q_t), np.sin(q_t)) if self._harmonic_block else None
        return np.ascontiguousarray(turned.T), harmonic, moments

    def one(self, q_rad: list[float]) -> list[float]:
        """Angles turned (without theta) of one pose, in pure Python."""
        q = q_rad if self._rows is None else correction_one(self._rows, q_rad)
        if not self._bending or self.gravity is None:
            return q
        bent = self.gravity.deflections_one([v + t for v, t in zip(q, self._theta, strict=True)])
        return [v + b for v, b in zip(q, bent, strict=True)]
