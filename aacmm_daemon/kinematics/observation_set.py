"""The observation set (docs/interfaces.md): reference points, seats, lengths and spheres, mixed.

Uncertainties. Each kind is weighted by its stated standard uncertainty, so a 1 µm bar length
counts 25 times as much as a 5 µm seating. The JSON may state them per kind at the top level,
`"uncertainty_mm": {"reference": 0.005, "seat": 0.005, "length": 0.001, "sphere": 0.005}`
(those are the defaults: a reference instrument such as a laser tracker, seating a ball in a
cone, a calibrated bar, probing a calibrated sphere), and per item as `"uncertainty_mm": u`
on any reference point, fixed point, distance or sphere. Only their ratios change the fit
(identify scales the covariance by the residual variance); the report's unit variance says
whether the stated values agree with the scatter actually found.

Weighted residuals are in mm of the kind with the most equations (`unit_mm`): the residual
standard deviation of the report then reads as that kind's scatter, and the solver's step
tolerance stays a length.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.artefacts import (
    DistanceObservation,
    FixedPointObservation,
    SphereObservation,
    check_uncertainty,
)
from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.observations import ObservationBlock, ReferencePoints
from aacmm_daemon.kinematics.parameters import JOINTS
from aacmm_daemon.kinematics.pose_temperatures import parse_state
from aacmm_daemon.kinematics.seats import DEFAULT_LENGTH_MM, DEFAULT_SEAT_MM, FixedPoints
from aacmm_daemon.kinematics.spheres import DEFAULT_SPHERE_MM, Spheres

KINDS = ("reference_points", "fixed_points", "distances", "spheres")
DEFAULT_UNCERTAINTY_MM: Mapping[str, float] = {
    "reference": 0.005,
    "seat": DEFAULT_SEAT_MM,
    "length": DEFAULT_LENGTH_MM,
    "sphere": DEFAULT_SPHERE_MM,
}


@dataclass(frozen=True, eq=False)
class ReferencePointTable:
    """Poses (N, 6, degrees), reference points (N, 3, mm), per-point uncertainty (NaN: default)."""

    q_deg: np.ndarray
    xyz_mm: np.ndarray
    uncertainty_mm: np.ndarray
    temperatures_c: tuple[object, ...] | None = None
    """Per point: the arm's temperature when it was taken (°C, one or per sensor), or None."""

    def __post_init__(self) -> None:
        checked = ReferencePoints(self.q_deg, self.xyz_mm, label="reference points")
        spread = np.broadcast_to(np.asarray(self.uncertainty_mm, dtype=float), checked.poses)
        bad = np.flatnonzero(~(np.isnan(spread) | ((spread > 0.0) & np.isfinite(spread))))
        if bad.size:
            raise CalibrationError(
                f"reference points: pose {bad[0] + 1}: uncertainty_mm must be a positive, "
                f"finite number of mm, got {spread[bad[0]]}"
            )
        for name, value in (
            ("q_deg", checked.q_deg),
            ("xyz_mm", checked.reference_mm),
            ("uncertainty_mm", spread.copy()),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def to_list(self) -> list[dict[str, Any]]:
        rows: list[dict[str, Any]] = []
        for q, xyz, u in zip(self.q_deg, self.xyz_mm, self.uncertainty_mm, strict=True):
            row: dict[str, Any] = {"q_deg": q.tolist(), "xyz_mm": xyz.tolist()}
            if not math.isnan(u):
                row["uncertainty_mm"] = float(u)
            rows.append(row)
        for row, state in zip(rows, self.temperatures_c or (), strict=False):
            if state is not None:
                row["temperatures_c"] = list(state)
        return rows


def _numbers(value: Any, size: int, where: str) -> list[float]:
    """A JSON list of `size` numbers (non-finite ones pass: the kinds name them precisely)."""
    if (
        not isinstance(value, list)
        or len(value) != size
        or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
    ):
        raise CalibrationError(f"{where}: expected a list of {size} numbers, got {value!r}")
    return [float(v) for v in value]


def _poses(value: Any, where: str) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise CalibrationError(f"{where}: expected a non-empty list of poses [q1..q6] in degrees")
    return np.array([_numbers(q, JOINTS, f"{where}[{i}]") for i, q in enumerate(value)])


def _entry(value: Any, where: str, required: Sequence[str]) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise CalibrationError(f"{where}: expected an object")
    missing = [key for key in required if key not in value]
    if missing:
        raise CalibrationError(f"{where}: missing {', '.join(map(repr, missing))}")
    return value


def _reference_table(entries: list[Any], where: str) -> ReferencePointTable:
    q, xyz, spread, temperatures = [], [], [], []
    for i, raw in enumerate(entries):
        entry = _entry(raw, f"{where}[{i}]", ("q_deg", "xyz_mm"))
        q.append(_numbers(entry["q_deg"], JOINTS, f"{where}[{i}].q_deg"))
        xyz.append(_numbers(entry["xyz_mm"], 3, f"{where}[{i}].xyz_mm"))
        given = check_uncertainty(entry.get("uncertainty_mm"), f"{where}[{i}]")
        spread.append(math.nan if given is None else given)
        temperatures.append(entry.get("temperatures_c"))
        if temperatures[-1] is not None:
            temperatures[-1] = parse_state(temperatures[-1], f"{where}[{i}]")
    stated = tuple(temperatures) if any(t is not None for t in temperatures) else None
    return ReferencePointTable(np.array(q), np.array(xyz), np.array(spread), stated)


def _count(number: int, noun: str) -> str:
    plural = noun + ("es" if noun.endswith("ch") else "s")
    return f"{number} {noun if number == 1 else plural}"


def _uncertainties(value: Any) -> Mapping[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise CalibrationError(
            f"uncertainty_mm must be an object such as {{'seat': 0.005}}, got {value!r}"
        )
    return value


def _items(document: Mapping[str, Any], kind: str, source: str) -> list[Any]:
    value = document.get(kind)
    if value is None:
        return []
    if not isinstance(value, list):
        raise CalibrationError(f"{source}: '{kind}' must be a list")
    return value


def _parse(kind: str, raw: Any, where: str) -> Any:
    """One artefact item; its messages are prefixed with its path in the document."""
    try:
        return _item(kind, raw, where)
    except CalibrationError as exc:
        text = str(exc)
        raise CalibrationError(text if text.startswith(where) else f"{where}: {text}") from None


def _item(kind: str, raw: Any, where: str) -> Any:
    if kind == "fixed_points":
        entry = _entry(raw, where, ("id", "q_deg"))
        return FixedPointObservation(
            entry["id"], _poses(entry["q_deg"], f"{where}.q_deg"), entry.get("uncertainty_mm")
        )
    if kind == "distances":
        entry = _entry(raw, where, ("between", "length_mm"))
        return DistanceObservation(
            entry["between"],
            entry["length_mm"],
            entry.get("uncertainty_mm"),
            entry.get("cte_ppm_per_k"),
            entry.get("temperature_c"),
        )
    entry = _entry(raw, where, ("id", "center_radius_mm", "q_deg"))
    return SphereObservation(
        entry["id"],
        entry["center_radius_mm"],
        _poses(entry["q_deg"], f"{where}.q_deg"),
        entry.get("uncertainty_mm"),
    )


@dataclass(frozen=True, eq=False)
class ObservationSet:
    """Observations of any kinds for one calibration; checked as a whole on construction."""

    reference_points: ReferencePointTable | None = None
    fixed_points: tuple[FixedPointObservation, ...] = ()
    distances: tuple[DistanceObservation, ...] = ()
    spheres: tuple[SphereObservation, ...] = ()
    uncertainty_mm: Mapping[str, float] = field(default_factory=dict)
    extras: Mapping[str, Any] = field(default_factory=dict)
    stated_kinds: frozenset[str] = field(init=False, default=frozenset())
    """The kinds whose uncertainty the set states (the others take DEFAULT_UNCERTAINTY_MM)."""

    def __post_init__(self) -> None:
        for name in ("fixed_points", "distances", "spheres"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        unknown = sorted(set(self.uncertainty_mm) - set(DEFAULT_UNCERTAINTY_MM))
        if unknown:
            raise CalibrationError(
                f"uncertainty_mm: unknown kind(s) {', '.join(map(repr, unknown))}; "
                f"known kinds are {', '.join(DEFAULT_UNCERTAINTY_MM)}"
            )
        stated = {
            k: check_uncertainty(v, f"uncertainty_mm.{k}")
            for k, v in self.uncertainty_mm.items()
            if v is not None
        }
        object.__setattr__(self, "uncertainty_mm", {**DEFAULT_UNCERTAINTY_MM, **stated})
        object.__setattr__(self, "stated_kinds", frozenset(stated))
        object.__setattr__(self, "extras", dict(self.extras))
        ids = [item.id for item in (*self.fixed_points, *self.spheres)]
        repeated = sorted({i for i in ids if ids.count(i) > 1})
        if repeated:
            raise CalibrationError(
                f"the id(s) {', '.join(map(repr, repeated))} name more than one fixed point or "
                "sphere: give every artefact its own id"
            )
        seats = [p.id for p in self.fixed_points]
        for k, distance in enumerate(self.distances):
            for end in distance.between:
                if end not in seats:
                    known = ", ".join(seats) if seats else "none"
                    raise CalibrationError(
                        f"distances[{k}]: {end!r} is not a fixed point of this set (fixed "
                        f"points: {known}); a distance joins two seats that are also listed "
                        "under fixed_points"
                    )
        if self.reference_points is None and not self.fixed_points and not self.spheres:
            raise CalibrationError(
                "the observation set is empty: it needs reference points, fixed points "
                "(seats touched in several articulations) or spheres"
            )

    @classmethod
    def from_reference_points(
        cls, q_deg: object, xyz_mm: object, uncertainty_mm: float | None = None
    ) -> ObservationSet:
        table = ReferencePointTable(q_deg, xyz_mm, np.array(math.nan))
        stated = {} if uncertainty_mm is None else {"reference": uncertainty_mm}
        return cls(reference_points=table, uncertainty_mm=stated)

    @classmethod
    def from_dict(
        cls, document: Mapping[str, Any], source: str = "observation set"
    ) -> ObservationSet:
        """Parse the observation-set JSON; messages start with `source` and the entry's path."""
        if not isinstance(document, Mapping):
            raise CalibrationError(
                f"{source}: expected a JSON object with reference_points, fixed_points, "
                "distances and/or spheres"
            )
        try:
            points = _items(document, "reference_points", source)
            parsed = {
                kind: tuple(
                    _parse(kind, raw, f"{kind}[{i}]")
                    for i, raw in enumerate(_items(document, kind, source))
                )
                for kind in KINDS[1:]
            }
            return cls(
                reference_points=_reference_table(points, "reference_points") if points else None,
                uncertainty_mm=_uncertainties(document.get("uncertainty_mm")),
                extras={k: v for k, v in document.items() if k not in (*KINDS, "uncertainty_mm")},
                **parsed,
            )
        except CalibrationError as exc:
            message = str(exc)
            raise CalibrationError(
                message if message.startswith(source) else f"{source}: {message}"
            ) from None

    @classmethod
    def coerce(cls, value: object, what: str = "observations") -> ObservationSet:
        """An ObservationSet as it is, or parsed from its JSON document."""
        if isinstance(value, ObservationSet):
            return value
        if isinstance(value, Mapping):
            return cls.from_dict(value)
        raise CalibrationError(
            f"{what} must be an observation set (or its JSON document), got {type(value).__name__}"
        )

    def to_dict(self) -> dict[str, Any]:
        document: dict[str, Any] = dict(self.extras)
        if self.reference_points is not None:
            document["reference_points"] = self.reference_points.to_list()
        for kind in KINDS[1:]:
            items = getattr(self, kind)
            if items:
                document[kind] = [item.to_dict() for item in items]
        document["uncertainty_mm"] = dict(self.uncertainty_mm)
        return document

    @property
    def kinds(self) -> tuple[str, ...]:
        """The kinds present, in KINDS order."""
        present = {
            "reference_points": self.reference_points is not None,
            "fixed_points": bool(self.fixed_points),
            "distances": bool(self.distances),
            "spheres": bool(self.spheres),
        }
        return tuple(kind for kind in KINDS if present[kind])

    @property
    def poses(self) -> int:
        """Every captured articulation: reference poses, seat touches and sphere points."""
        reference = 0 if self.reference_points is None else self.reference_points.q_deg.shape[0]
        return reference + sum(len(i.q_deg) for i in (*self.fixed_points, *self.spheres))

    def describe(self) -> str:
        """'50 reference points, 96 touches of 8 fixed points, 2 distances, ...'."""
        parts = []
        if self.reference_points is not None:
            parts.append(_count(self.reference_points.q_deg.shape[0], "reference point"))
        if self.fixed_points:
            touches = sum(len(p.q_deg) for p in self.fixed_points)
            parts.append(
                f"{_count(touches, 'touch')} of {_count(len(self.fixed_points), 'fixed point')}"
            )
        if self.distances:
            parts.append(_count(len(self.distances), "distance"))
        if self.spheres:
            points = sum(len(s.q_deg) for s in self.spheres)
            parts.append(f"{_count(points, 'point')} on {_count(len(self.spheres), 'sphere')}")
        return ", ".join(parts)

    @property
    def unit_mm(self) -> float:
        """The set-level uncertainty of the kind with the most equations.

        Weighted residuals are in mm of that kind, so the residual standard deviation reads as
        its scatter (a seat touch's, say) and the solver's step tolerance stays a length.
        """
        u = self.uncertainty_mm
        reference = 0 if self.reference_points is None else self.reference_points.q_deg.shape[0]
        equations = {
            "reference": 3 * reference,
            "seat": 3 * sum(len(p.q_deg) for p in self.fixed_points),
            "length": len(self.distances),
            "sphere": sum(len(s.q_deg) for s in self.spheres),
        }
        return u[max(equations, key=lambda kind: equations[kind])]

    def blocks(self) -> list[ObservationBlock]:
        """One residual block per kind present, weighted against each other."""
        unit, u = self.unit_mm, self.uncertainty_mm
        blocks: list[ObservationBlock] = []
        if self.reference_points is not None:
            table = self.reference_points
            spread = np.where(np.isnan(table.uncertainty_mm), u["reference"], table.uncertainty_mm)
            blocks.append(
                ReferencePoints(
                    table.q_deg,
                    table.xyz_mm,
                    (unit / spread) ** 2,
                    label="reference points",
                    distinct=False,
                    normalise=False,
                    temperatures_c=table.temperatures_c,
                )
            )
        if self.fixed_points:
            blocks.append(
                FixedPoints(
                    self.fixed_points,
                    self.distances,
                    unit_mm=unit,
                    seat_mm=u["seat"],
                    length_mm=u["length"],
                )
            )
        if self.spheres:
            blocks.append(Spheres(self.spheres, unit_mm=unit, sphere_mm=u["sphere"]))
        return blocks
