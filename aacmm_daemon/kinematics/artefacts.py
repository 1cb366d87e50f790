"""The artefact items of an observation set: seats, calibrated lengths and spheres.

Each item checks itself on construction and names itself in its messages ("fixed point
'cone-A'"), so a technician knows which artefact to touch again. Uncertainties are standard
uncertainties in mm; None means "the observation set's default for this kind".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.observations import check_duplicates, check_poses

MIN_SEAT_ARTICULATIONS = 3
"""Three articulations give nine equations for a seat's three coordinates; twelve are usual."""
MIN_SPHERE_POINTS = 4
"""Three points on a sphere of known radius leave two mirror-image centres; four decide."""


def check_identifier(value: object, what: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise CalibrationError(f"{what}: the id must be a non-empty text, got {value!r}")
    return value


def check_length(value: object, what: str) -> float:
    """A positive, finite number of mm."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
        raise CalibrationError(f"{what} must be a number of mm, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or number <= 0.0:
        raise CalibrationError(f"{what} must be a positive, finite number of mm, got {value!r}")
    return number


def check_uncertainty(value: object, what: str) -> float | None:
    return None if value is None else check_length(value, f"{what}: uncertainty_mm")


def artefact_entries(
    kind: str, ids: list[str], nuisance: np.ndarray, uncertainty: object
) -> list[dict[str, object]]:
    """The report entries of artefact points: position (mm) and standard uncertainty (mm)."""
    positions = np.asarray(nuisance, dtype=float).reshape(-1, 3)
    spread = None if uncertainty is None else np.asarray(uncertainty, dtype=float).reshape(-1, 3)
    return [
        {
            "kind": kind,
            "id": ident,
            "position_mm": positions[k].tolist(),
            "uncertainty_mm": None if spread is None else spread[k].tolist(),
        }
        for k, ident in enumerate(ids)
    ]


def _articulations(q_deg: object, label: str, minimum: int, hint: str) -> np.ndarray:
    q = check_poses(q_deg, label)
    if q.shape[0] < minimum:
        raise CalibrationError(
            f"{label} has {q.shape[0]} articulation(s), fewer than the {minimum} needed: {hint}"
        )
    check_duplicates(q, label)
    q.setflags(write=False)
    return q


@dataclass(frozen=True, eq=False)
class FixedPointObservation:
    """One conical seat touched in many articulations; its position is a nuisance parameter."""

    id: str
    q_deg: np.ndarray
    uncertainty_mm: float | None = None

    def __post_init__(self) -> None:
        ident = check_identifier(self.id, "fixed point")
        label = f"fixed point {ident!r}"
        hint = "seat the probe in the cone in more, clearly different articulations (12 is usual)"
        object.__setattr__(
            self, "q_deg", _articulations(self.q_deg, label, MIN_SEAT_ARTICULATIONS, hint)
        )
        object.__setattr__(self, "uncertainty_mm", check_uncertainty(self.uncertainty_mm, label))

    def to_dict(self) -> dict[str, object]:
        document: dict[str, object] = {"id": self.id, "q_deg": self.q_deg.tolist()}
        if self.uncertainty_mm is not None:
            document["uncertainty_mm"] = self.uncertainty_mm
        return document


@dataclass(frozen=True, eq=False)
class DistanceObservation:
    """A calibrated length between two fixed points of the same set (a bar's two end seats)."""

    between: tuple[str, str]
    length_mm: float
    uncertainty_mm: float | None = None
    cte_ppm_per_k: float | None = None
    """The bar's expansion coefficient; with `temperature_c` the length used is the
    certificate's `length_mm` (at 20 °C) expanded to the bar's temperature."""
    temperature_c: float | None = None

    @property
    def effective_length_mm(self) -> float:
        if self.cte_ppm_per_k is None or self.temperature_c is None:
            return self.length_mm
        return self.length_mm * (1.0 + 1e-6 * self.cte_ppm_per_k * (self.temperature_c - 20.0))

    def __post_init__(self) -> None:
        ends = self.between
        if isinstance(ends, str) or not hasattr(ends, "__len__") or len(ends) != 2:
            raise CalibrationError(
                f"distance: 'between' must name two fixed points, got {self.between!r}"
            )
        first, second = (check_identifier(e, "distance end") for e in ends)
        label = f"distance {first!r}-{second!r}"
        if first == second:
            raise CalibrationError(f"{label}: both ends are the same fixed point")
        object.__setattr__(self, "between", (first, second))
        object.__setattr__(self, "length_mm", check_length(self.length_mm, f"{label}: length_mm"))
        object.__setattr__(self, "uncertainty_mm", check_uncertainty(self.uncertainty_mm, label))
        for key, low, high in (("cte_ppm_per_k", -5.0, 100.0), ("temperature_c", -40.0, 85.0)):
            value = getattr(self, key)
            if value is not None and (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not low <= value <= high
            ):
                raise CalibrationError(f"{label}: {key} must be a number in {low:g}..{high:g}")

    def to_dict(self) -> dict[str, object]:
        document: dict[str, object] = {"between": list(self.between), "length_mm": self.length_mm}
        for key in ("uncertainty_mm", "cte_ppm_per_k", "temperature_c"):
            if getattr(self, key) is not None:
                document[key] = getattr(self, key)
        return document


@dataclass(frozen=True, eq=False)
class SphereObservation:
    """Probe-ball centres on a sphere of known radius around an unknown (nuisance) centre.

    `center_radius_mm` is where the ball centres lie: the sphere's radius plus the ball's when
    probed from outside.
    """

    id: str
    center_radius_mm: float
    q_deg: np.ndarray
    uncertainty_mm: float | None = None

    def __post_init__(self) -> None:
        ident = check_identifier(self.id, "sphere")
        label = f"sphere {ident!r}"
        radius = check_length(self.center_radius_mm, f"{label}: center_radius_mm")
        object.__setattr__(self, "center_radius_mm", radius)
        hint = "probe more points spread over the sphere (25 is usual)"
        object.__setattr__(
            self, "q_deg", _articulations(self.q_deg, label, MIN_SPHERE_POINTS, hint)
        )
        object.__setattr__(self, "uncertainty_mm", check_uncertainty(self.uncertainty_mm, label))

    def to_dict(self) -> dict[str, object]:
        document: dict[str, object] = {
            "id": self.id,
            "center_radius_mm": self.center_radius_mm,
            "q_deg": self.q_deg.tolist(),
        }
        if self.uncertainty_mm is not None:
            document["uncertainty_mm"] = self.uncertainty_mm
        return document
