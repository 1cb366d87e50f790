"""Sessions of any kind as one observation set (the JSON of docs/interfaces.md) for calibration.

Each session contributes by its kind: reference points (points with a `reference_mm` in `free`
and `reference` sessions), a fixed point (`cone`, `spat`), two fixed points and their distance
(`length_bar`) or a sphere (`sphere`, `location`). Fixed points and spheres are named
`<artefact id>@s<session id>`: a session is one placement, so the same cone or bar in two
sessions is two unknown positions.

The consistency figure compares two parameter sets on such data without any reference
instrument: how far each seat's points lie from their mean, each bar's length error, and each
sphere's radial residual about its best centre. With reference points only, it is the rms
distance error of the reference calibration.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aacmm_daemon.kinematics import ParameterSet, probe_points
from aacmm_daemon.services.artefacts import (
    BAR_KINDS,
    REFERENCE_KINDS,
    SEAT_KINDS,
    SPHERE_KINDS,
    artefact_of,
    bar_ends,
    require_points,
)
from aacmm_daemon.services.errors import InvalidInputError, NotFoundError
from aacmm_daemon.services.traceability import artefact_entry
from aacmm_daemon.store import CalibrationPoints, Session, Store, StoredPoint
from aacmm_daemon.verification import VerificationError, fit_sphere

MIN_SEAT_POINTS = 2
MIN_SPHERE_POINTS = 4


@dataclass(frozen=True)
class Contribution:
    """What one session gave to the observation set (reported with the calibration)."""

    session_id: int
    kind: str
    observation: str
    id: str | None
    point_ids: tuple[int, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "session_id": self.session_id,
            "kind": self.kind,
            "observation": self.observation,
            "id": self.id,
            "points": len(self.point_ids),
        }


@dataclass
class ObservationData:
    """Observations gathered from sessions, ready for `identify` and for the consistency check."""

    reference_q_deg: list[np.ndarray] = field(default_factory=list)
    reference_mm: list[np.ndarray] = field(default_factory=list)
    reference_temperatures: list[list[tuple[float, ...] | None]] = field(default_factory=list)
    """Per reference session, per reference point: the arm's temperatures then, or None."""
    fixed_points: list[tuple[str, np.ndarray]] = field(default_factory=list)
    distances: list[tuple[str, str, float]] = field(default_factory=list)
    spheres: list[tuple[str, float, np.ndarray]] = field(default_factory=list)
    contributions: list[Contribution] = field(default_factory=list)
    reference_uncertainty_mm: list[float | None] = field(default_factory=list)
    """Per reference session: its instrument's stated uncertainty (None: not stated)."""
    uncertainty_mm: dict[str, float] = field(default_factory=dict)
    """Stated uncertainties of fixed points, spheres and distances, by observation id."""
    artefacts: list[dict[str, Any]] = field(default_factory=list)
    """Per session: its artefact's id, certificate, stated uncertainty and temperature."""

    @property
    def reference_only(self) -> bool:
        return not (self.fixed_points or self.spheres)

    @property
    def plain_references(self) -> bool:
        """Reference points alone, none with temperatures: `identify` takes (q, reference)."""
        warm = any(group.count(None) < len(group) for group in self.reference_temperatures)
        return self.reference_only and not warm

    def references(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 6) degrees and (N, 3) mm of every reference point."""
        return (
            np.concatenate(self.reference_q_deg).reshape(-1, 6),
            np.concatenate(self.reference_mm).reshape(-1, 3),
        )

    def observation_set(self) -> dict[str, Any]:
        """The observation-set JSON of docs/interfaces.md (only the non-empty lists)."""
        document: dict[str, Any] = {}
        if self.reference_q_deg:
            document["reference_points"] = [
                {"q_deg": row, "xyz_mm": point, **_stated(u)}
                | ({} if warm is None else {"temperatures_c": list(warm)})
                for q, xyz, u, warms in zip(
                    self.reference_q_deg,
                    self.reference_mm,
                    self.reference_uncertainty_mm,
                    self.reference_temperatures,
                    strict=True,
                )
                for row, point, warm in zip(q.tolist(), xyz.tolist(), warms, strict=True)
            ]
        stated = self.uncertainty_mm
        if self.fixed_points:
            document["fixed_points"] = [
                {"id": i, "q_deg": q.tolist(), **_stated(stated.get(i))}
                for i, q in self.fixed_points
            ]
        if self.distances:
            document["distances"] = [
                {"between": [a, b], "length_mm": length, **_stated(stated.get(f"{a}|{b}"))}
                for a, b, length in self.distances
            ]
        if self.spheres:
            document["spheres"] = [
                {"id": i, "center_radius_mm": r, "q_deg": q.tolist(), **_stated(stated.get(i))}
                for i, r, q in self.spheres
            ]
        return document

    @property
    def states_uncertainty(self) -> bool:
        """Whether any session stated an uncertainty (then only an observation set says it)."""
        return bool(self.uncertainty_mm) or any(
            u is not None for u in self.reference_uncertainty_mm
        )

    def point_ids(self) -> tuple[np.ndarray, np.ndarray]:
        """Session ids and point ids (int64) of every point, in the order the report's `points`
        lists them: reference points, then seat touches, then sphere points."""
        ordered = [
            c
            for observation in ("reference_points", "fixed_point", "sphere")
            for c in self.contributions
            if c.observation == observation
        ]
        counts = [len(c.point_ids) for c in ordered]
        sessions = np.repeat(np.array([c.session_id for c in ordered], dtype=np.int64), counts)
        points = itertools.chain.from_iterable(c.point_ids for c in ordered)
        return sessions, np.fromiter(points, np.int64, sum(counts))

    def consistency_rms_mm(self, parameters: ParameterSet) -> float:
        """Pooled rms (mm) of every residual the data defines without knowing the artefacts'
        positions: see the module docstring."""
        parts: list[np.ndarray] = []
        if self.reference_q_deg:
            q, xyz = self.references()
            parts.append(np.linalg.norm(probe_points(parameters, q) - xyz, axis=1))
        seats = {}
        for seat_id, q in self.fixed_points:
            points = probe_points(parameters, q)
            seats[seat_id] = points.mean(axis=0)
            parts.append(np.linalg.norm(points - seats[seat_id], axis=1))
        for a, b, length in self.distances:
            parts.append(np.array([np.linalg.norm(seats[a] - seats[b]) - length]))
        for sphere_id, radius, q in self.spheres:
            try:
                fit = fit_sphere(probe_points(parameters, q), radius_mm=radius)
            except VerificationError as exc:
                raise InvalidInputError(f"sphere {sphere_id}: {exc}") from None
            parts.append(np.asarray(fit.residuals_mm))
        residuals = np.concatenate(parts)
        return float(math.sqrt(np.mean(residuals * residuals)))


def _stated(value: float | None) -> dict[str, float]:
    return {} if value is None else {"uncertainty_mm": float(value)}


def _ids(points: Sequence[StoredPoint]) -> tuple[int, ...]:
    return tuple(p.id for p in points)


def load_session(store: Store, session_id: int) -> tuple[Session, list[StoredPoint]]:
    session = store.session(session_id)
    points = store.points(session_id)
    if session is None or points is None:
        raise NotFoundError(f"session {session_id} does not exist")
    return session, points


def _valid(readings: tuple[float | None, ...] | None) -> tuple[float, ...] | None:
    """Readings with every sensor valid, or None (the set's own temperature state)."""
    if readings is None or not readings or any(v is None for v in readings):
        return None
    return tuple(float(v) for v in readings if v is not None)


def add_session(
    data: ObservationData, session: Session, points: CalibrationPoints, parameters: ParameterSet
) -> None:
    """Add one session's observations; `parameters` only tells a bar's two ends apart."""
    kind = session.kind
    name = None if session.artefact is None else session.artefact.get("id")
    stated = None if session.artefact is None else session.artefact.get("uncertainty_mm")
    label = f"{name}@s{session.id}"
    if kind in REFERENCE_KINDS:
        q, reference = points.q_deg[points.referenced], points.reference_mm[points.referenced]
        if len(q) == 0:
            raise InvalidInputError(
                f"session {session.id} has no points with a reference_mm: capture points with "
                "the reference instrument's coordinates before calibrating"
            )
        data.reference_q_deg.append(q)
        data.reference_mm.append(reference)
        data.reference_uncertainty_mm.append(stated)
        mask = points.referenced.tolist()
        referenced = tuple(itertools.compress(points.ids, mask))
        readings = points.temperatures_c
        data.reference_temperatures.append(
            [None] * len(referenced)
            if readings.count(None) == len(readings)
            else [_valid(t) for t in itertools.compress(readings, mask)]
        )
        data.contributions.append(
            Contribution(session.id, kind, "reference_points", name, referenced)
        )
    elif kind in SEAT_KINDS:
        require_points(session, points, MIN_SEAT_POINTS)
        data.fixed_points.append((label, points.q_deg))
        if stated is not None:
            data.uncertainty_mm[label] = stated
        contribution = Contribution(session.id, kind, "fixed_point", label, points.ids)
        data.contributions.append(contribution)
    elif kind in BAR_KINDS:
        artefact = artefact_of(session)
        q = points.q_deg
        ends = bar_ends(session, probe_points(parameters, q))
        labels = tuple(f"{end}@s{session.id}" for end in ends.ids)
        for end_label, group in zip(labels, (ends.first, ends.second), strict=True):
            data.fixed_points.append((end_label, q[group]))
            data.contributions.append(
                Contribution(
                    session.id, kind, "fixed_point", end_label, tuple(points.ids[i] for i in group)
                )
            )
        data.distances.append((labels[0], labels[1], float(artefact["length_mm"])))
        if stated is not None:
            data.uncertainty_mm[f"{labels[0]}|{labels[1]}"] = stated
        data.contributions.append(Contribution(session.id, kind, "distance", label, ()))
    elif kind in SPHERE_KINDS:
        artefact = artefact_of(session)
        require_points(session, points, MIN_SPHERE_POINTS)
        data.spheres.append((label, float(artefact["center_radius_mm"]), points.q_deg))
        if stated is not None:
            data.uncertainty_mm[label] = stated
        data.contributions.append(Contribution(session.id, kind, "sphere", label, points.ids))
    else:
        raise InvalidInputError(
            f"session {session.id} is of kind {kind!r}, which a calibration cannot use"
        )


def collect(store: Store, session_ids: Sequence[int], parameters: ParameterSet) -> ObservationData:
    data = ObservationData()
    for session_id in session_ids:
        found = store.calibration_session(session_id)
        if found is None:
            raise NotFoundError(f"session {session_id} does not exist")
        session, points = found
        add_session(data, session, points, parameters)
        data.artefacts.append(artefact_entry(session.id, session.kind, session.artefact))
    return data
