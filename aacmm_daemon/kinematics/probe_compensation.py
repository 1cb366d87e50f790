"""Probe compensation: the active probe's offset from one cone touched in several articulations.

The routine a technician runs after changing a probe: the arm's geometry is trusted, only
probe_x, probe_y and probe_z change, with the cone's position as a nuisance parameter. The
tip is P = R_06(q) p + o_6(q), linear in the offset p and the seat X, so the solve converges in
one step from any old offset; a pivot about one axis only (every touch turning the probe about
the same line) leaves the offset along that line undetermined, and the check names it.

The SPAT-like figures are those of ASME B89.4.22 about the mean point (which is the fitted seat
of a single cone): the largest radial deviation, 2·sqrt(Σ δ² / (n − 1)), and (max − min)/2 per
axis, with the previous offset (before) and the identified one (after).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.artefacts import FixedPointObservation
from aacmm_daemon.kinematics.conditioning import check_conditioning
from aacmm_daemon.kinematics.diagnostics import uncertainties
from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.forward import probe_points
from aacmm_daemon.kinematics.identification import not_converged
from aacmm_daemon.kinematics.jacobian import INDEX
from aacmm_daemon.kinematics.parameters import PROBE_NAMES, ParameterSet
from aacmm_daemon.kinematics.seats import DEFAULT_SEAT_MM, FixedPoints
from aacmm_daemon.kinematics.solver import MAX_ITERATIONS, solve

Vector = tuple[float, float, float]
_CONE = "cone"


def _vector(values: Sequence[float]) -> Vector:
    x, y, z = (float(v) for v in values)
    return x, y, z


def spat_figures(points_mm: np.ndarray) -> dict[str, Any]:
    """Scatter of points measured in one seat: ASME B89.4.22 δ_max and 2s, and half ranges."""
    radial = np.linalg.norm(points_mm - points_mm.mean(axis=0), axis=1)
    half_range = (points_mm.max(axis=0) - points_mm.min(axis=0)) / 2.0
    return {
        "max_radial_mm": float(radial.max()),
        "two_sigma_radial_mm": float(2.0 * np.sqrt(np.sum(radial**2) / (radial.size - 1))),
        "half_range_mm": dict(zip("xyz", map(float, half_range), strict=True)),
    }


@dataclass(frozen=True)
class ProbeCalibration:
    """The identified probe offset and what it is worth, in mm."""

    parameters: ParameterSet
    previous_probe_mm: Vector
    probe_mm: Vector
    uncertainty_mm: Vector | None
    seat_mm: Vector
    seat_uncertainty_mm: Vector | None
    articulations: int
    residual_sigma_mm: float | None
    sensitivity: float
    spat_before: dict[str, Any]
    spat_after: dict[str, Any]
    converged: bool
    iterations: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "parameters": self.parameters.to_dict(),
            "previous_probe_mm": list(self.previous_probe_mm),
            "probe_mm": list(self.probe_mm),
            "change_mm": (np.subtract(self.probe_mm, self.previous_probe_mm)).tolist(),
            "uncertainty_mm": None if self.uncertainty_mm is None else list(self.uncertainty_mm),
            "seat_mm": list(self.seat_mm),
            "seat_uncertainty_mm": (
                None if self.seat_uncertainty_mm is None else list(self.seat_uncertainty_mm)
            ),
            "articulations": self.articulations,
            "residual_sigma_mm": self.residual_sigma_mm,
            "sensitivity": self.sensitivity,
            "spat": {"before": self.spat_before, "after": self.spat_after},
            "solver": {
                "method": "levenberg-marquardt",
                "converged": self.converged,
                "iterations": self.iterations,
            },
        }


def _checked(block: FixedPoints, parameters: ParameterSet, nuisance: np.ndarray) -> float:
    _, arm, own = block.linearise(parameters, nuisance)
    columns = [INDEX[n] for n in PROBE_NAMES]
    try:
        return check_conditioning(
            np.hstack([own, arm[:, columns]]), [*block.nuisance_names, *PROBE_NAMES], generic=False
        )
    except CalibrationError as exc:
        raise CalibrationError(
            f"probe compensation: {exc}. Seat the probe in the cone with the handle tilted in "
            "clearly different directions (turn the wrist joints 4 to 6 between touches)"
        ) from None


def identify_probe(
    parameters: ParameterSet,
    cone_q_deg: object,
    *,
    uncertainty_mm: float | None = None,
    max_iterations: int = MAX_ITERATIONS,
) -> ProbeCalibration:
    """Identify probe_x/y/z from (N, 6) degrees touching one cone; the rest of `parameters` held.

    `parameters` carries the previous offset (the starting point and the "before" figures).
    """
    cone = FixedPointObservation(_CONE, cone_q_deg, uncertainty_mm)
    seat = uncertainty_mm or DEFAULT_SEAT_MM
    block = FixedPoints([cone], unit_mm=seat, seat_mm=seat)
    start = block.nuisance_start(parameters)
    sensitivity = _checked(block, parameters, start)
    solution = solve(
        [block],
        parameters,
        [INDEX[n] for n in PROBE_NAMES],
        nuisance=[start],
        max_iterations=max_iterations,
    )
    if not solution.converged:
        raise not_converged(solution)
    names = [*PROBE_NAMES, *block.nuisance_names]
    spread, sigma = uncertainties(solution, names, block.equations)
    count = cone.q_deg.shape[0]
    found = solution.parameters.with_extras(
        name=f"probe compensation from {count} cone articulations"
    )

    def triple(keys: Sequence[str]) -> Vector | None:
        return None if sigma is None else _vector([spread[k] for k in keys])

    return ProbeCalibration(
        parameters=found,
        previous_probe_mm=parameters.probe_mm,
        probe_mm=found.probe_mm,
        uncertainty_mm=triple(PROBE_NAMES),
        seat_mm=_vector(solution.nuisance[0]),
        seat_uncertainty_mm=triple(block.nuisance_names),
        articulations=count,
        residual_sigma_mm=sigma,
        sensitivity=sensitivity,
        spat_before=spat_figures(probe_points(parameters, cone.q_deg)),
        spat_after=spat_figures(probe_points(found, cone.q_deg)),
        converged=solution.converged,
        iterations=solution.iterations,
    )
