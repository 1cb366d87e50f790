"""Spheres of known radius around unknown centres, as a residual block.

Every probed point gives one radial residual |P - C| - R, with C (three nuisance parameters
per sphere) identified with the arm. The calibrated radius carries a length, so spheres fix
the overall scale; the placement of the arm on its base stays unobservable, as with seats.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.artefacts import (
    SphereObservation,
    artefact_entries,
)
from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.forward import ForwardModel
from aacmm_daemon.kinematics.generic_artefacts import GENERIC_SPHERE_RADIUS_MM, generic_spheres
from aacmm_daemon.kinematics.model_jacobian import model_jacobian
from aacmm_daemon.kinematics.observations import State
from aacmm_daemon.kinematics.parameters import ParameterSet
from aacmm_daemon.kinematics.statistics import axis_statistics

DEFAULT_SPHERE_MM = 0.005
"""Probing a calibrated sphere: form, probing and seating together, a few µm."""
_TINY_MM = 1e-12


def _centre_guess(points: np.ndarray) -> np.ndarray:
    """Algebraic sphere fit (|P|^2 = 2 P.C + k, linear); the mean if the points are too flat."""
    design = np.column_stack([2.0 * points, np.ones(points.shape[0])])
    solution, _, rank, _ = np.linalg.lstsq(design, np.sum(points**2, axis=1), rcond=None)
    return solution[:3] if rank == 4 else points.mean(axis=0)


class Spheres:
    """Probe-ball centres on spheres of known radius (`center_radius_mm`) around unknown centres."""

    kind = "spheres"

    def __init__(
        self,
        spheres: Sequence[SphereObservation],
        *,
        unit_mm: float = DEFAULT_SPHERE_MM,
        sphere_mm: float = DEFAULT_SPHERE_MM,
    ) -> None:
        self.spheres = tuple(spheres)
        if not self.spheres:
            raise CalibrationError("a sphere block needs at least one sphere")
        self.nuisance_names = tuple(f"{s.id}.{axis}" for s in self.spheres for axis in "xyz")
        self.q_deg = np.vstack([s.q_deg for s in self.spheres])
        self.q_rad = np.radians(self.q_deg)
        self.poses = self.equations = self.q_deg.shape[0]
        self._owner = np.concatenate([np.full(len(s.q_deg), k) for k, s in enumerate(self.spheres)])
        self._radius = np.array([s.center_radius_mm for s in self.spheres])[self._owner]
        scale = np.array([unit_mm / (s.uncertainty_mm or sphere_mm) for s in self.spheres])
        self._row_scale = scale[self._owner]

    def centres(self, nuisance: np.ndarray) -> np.ndarray:
        """(spheres, 3) mm."""
        return np.asarray(nuisance, dtype=float).reshape(-1, 3)

    def _radial(self, points: np.ndarray, nuisance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed radial errors (N,) and outward unit normals (N, 3) of (N, 3) points."""
        offset = points - self.centres(nuisance)[self._owner]
        distance = np.maximum(np.linalg.norm(offset, axis=1), _TINY_MM)
        return distance - self._radius, offset / distance[:, None]

    def radial_errors(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        """(N,) mm: distance of each ball centre from its sphere's centre minus the radius."""
        return self._radial(ForwardModel(parameters).points_rad(self.q_rad), nuisance)[0]

    def point_errors(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        """(N, 3) mm: the radial error as a vector along the surface normal."""
        radial, normal = self._radial(ForwardModel(parameters).points_rad(self.q_rad), nuisance)
        return radial[:, None] * normal

    def nuisance_start(self, parameters: ParameterSet) -> np.ndarray:
        points = ForwardModel(parameters).points_rad(self.q_rad)
        return np.concatenate(
            [_centre_guess(points[self._owner == k]) for k in range(len(self.spheres))]
        )

    def linearise(
        self, parameters: ParameterSet, nuisance: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        points, jac = model_jacobian(parameters, self.q_rad)
        radial, normal = self._radial(points.T, nuisance)
        arm = np.einsum("pcn,nc->np", jac, normal)
        own = np.zeros((self.equations, 3 * len(self.spheres)))
        rows = np.arange(self.equations)
        for axis in range(3):
            own[rows, 3 * self._owner + axis] = -normal[:, axis]
        scale = self._row_scale
        return radial * scale, arm * scale[:, None], own * scale[:, None]

    def residuals(self, parameters: ParameterSet, nuisance: np.ndarray) -> np.ndarray:
        return self.radial_errors(parameters, nuisance) * self._row_scale

    def generic_jacobian(
        self, parameters: ParameterSet
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        generic = generic_spheres(parameters)
        spheres = [
            SphereObservation(f"generic-sphere-{k}", GENERIC_SPHERE_RADIUS_MM, q)
            for k, q in enumerate(generic.q_deg)
        ]
        nuisance = generic.positions_mm.reshape(-1)
        _, arm, own = Spheres(spheres, unit_mm=1.0, sphere_mm=1.0).linearise(parameters, nuisance)
        return arm, own, nuisance

    def statistics(self, before: State, after: State) -> dict[str, dict[str, Any]]:
        radial = [self.radial_errors(*before), self.radial_errors(*after)]
        per_sphere = []
        for k, sphere in enumerate(self.spheres):
            mine = self._owner == k
            per_sphere.append(
                {
                    "id": sphere.id,
                    "points": int(np.count_nonzero(mine)),
                    "center_radius_mm": sphere.center_radius_mm,
                    "max_radial_mm_before": float(np.abs(radial[0][mine]).max()),
                    "max_radial_mm_after": float(np.abs(radial[1][mine]).max()),
                    "rms_radial_mm_after": float(np.sqrt(np.mean(radial[1][mine] ** 2))),
                }
            )
        return {
            "spheres": {
                "count": len(self.spheres),
                "points": self.poses,
                "before": axis_statistics(radial[0]),
                "after": axis_statistics(radial[1]),
                "per_sphere": per_sphere,
            }
        }

    def artefacts(self, nuisance: np.ndarray, uncertainty: np.ndarray | None) -> list[dict]:
        return artefact_entries("sphere", [a.id for a in self.spheres], nuisance, uncertainty)
