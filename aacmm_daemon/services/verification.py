"""Verification tests on captured sessions, computed with a chosen parameter set and stored.

The points are recomputed from their stored joint angles with the requested parameter set (by
default the active one), so the same session verified with the set before a calibration and
with the set after it gives the before and after figures of that calibration.

Which sessions each test takes:

- `spat`: one `cone` or `spat` session (ASME B89.4.22 SPAT).
- `sphere`: one `sphere` or `location` session, at least 25 points (P_Size, P_Form).
- `location`: two or more `sphere`/`location` sessions of the same sphere, one per
  articulation (ISO 10360-12 L_Dia).
- `length` / `volumetric`: one or more `length_bar` sessions, one per placement; within a
  session the k-th touch of the first end and the k-th touch of the second end make the k-th
  measured length (E_Uni; ASME volumetric test).

With `procedure` (verification/procedures.py) the sessions are the plan's positions: spat and
sphere then take one session per position and keep the worst, and the result says which part
of the plan is missing. With `mpe_mm` the result carries `pass`.

The store keeps a verification under its first session; the result lists every session, and
listing by session finds a verification under any of them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from aacmm_daemon.kinematics import ParameterSet, probe_points
from aacmm_daemon.services.artefacts import (
    BAR_KINDS,
    SEAT_KINDS,
    SPHERE_KINDS,
    artefact_of,
    bar_ends,
)
from aacmm_daemon.services.errors import InvalidInputError, NotFoundError
from aacmm_daemon.services.exports import joint_angles
from aacmm_daemon.services.observations import load_session
from aacmm_daemon.services.parameters import ParameterService
from aacmm_daemon.store import Session, Store, StoredPoint, VerificationRecord
from aacmm_daemon.verification import (
    articulated_location,
    length_test,
    spat,
    sphere_test,
    volumetric_test,
)
from aacmm_daemon.verification.procedures import judge, plan_named, plan_status, worst

Measured = list[tuple[Session, list[StoredPoint], np.ndarray]]
"""Each session with its points and their positions (N, 3 mm) under the chosen set."""

SESSION_KINDS: dict[str, tuple[str, ...]] = {
    "spat": SEAT_KINDS,
    "sphere": SPHERE_KINDS,
    "location": SPHERE_KINDS,
    "length": BAR_KINDS,
    "volumetric": BAR_KINDS,
}
SINGLE_SESSION = ("spat", "sphere")


def _spat(measured: Measured, options: dict[str, Any]) -> dict[str, Any]:
    return spat(measured[0][2]).to_dict()


def _sphere(measured: Measured, options: dict[str, Any]) -> dict[str, Any]:
    session, _, xyz = measured[0]
    artefact = artefact_of(session)
    return sphere_test(
        xyz,
        diameter_mm=float(artefact["diameter_mm"]),
        ball_diameter_mm=float(artefact["ball_diameter_mm"]),
    ).to_dict()


def _location(measured: Measured, options: dict[str, Any]) -> dict[str, Any]:
    artefacts = [artefact_of(session) for session, _, _ in measured]
    spheres = {(a["id"], a["diameter_mm"], a["ball_diameter_mm"]) for a in artefacts}
    if len(spheres) != 1:
        raise InvalidInputError(
            "the articulated location test measures ONE sphere in several articulations, but "
            f"these sessions name different spheres or sizes: {sorted(spheres)}"
        )
    radius = float(artefacts[0]["center_radius_mm"]) if options.get("hold_radius") else None
    return articulated_location([xyz for _, _, xyz in measured], center_radius_mm=radius).to_dict()


def _lengths(test: Callable[..., Any]) -> Callable[[Measured, dict[str, Any]], dict[str, Any]]:
    def run(measured: Measured, options: dict[str, Any]) -> dict[str, Any]:
        starts, ends, lengths = [], [], []
        for session, _, xyz in measured:
            split = bar_ends(session, xyz)
            if len(split.first) != len(split.second):
                raise InvalidInputError(
                    f"session {session.id}: end {split.ids[0]} has {len(split.first)} touches "
                    f"and end {split.ids[1]} has {len(split.second)}; the length test pairs "
                    "the k-th touch of each end, so touch both ends equally often"
                )
            starts.append(xyz[split.first])
            ends.append(xyz[split.second])
            lengths += [float(artefact_of(session)["length_mm"])] * len(split.first)
        return test(np.vstack(starts), np.vstack(ends), lengths).to_dict()

    return run


TESTS: dict[str, Callable[[Measured, dict[str, Any]], dict[str, Any]]] = {
    "spat": _spat,
    "sphere": _sphere,
    "location": _location,
    "length": _lengths(length_test),
    "volumetric": _lengths(volumetric_test),
}


def _counts(kind: str, measured: Measured) -> list[int]:
    """Per position (session): its points, or for a bar its repeats (touches of each end)."""
    if kind in ("length", "volumetric"):
        counts = []
        for session, _, xyz in measured:
            split = bar_ends(session, xyz)
            counts.append(min(len(split.first), len(split.second)))
        return counts
    return [len(points) for _, points, _ in measured]


class VerificationService:
    """Runs and stores verification tests; blocking (store and numpy), call from a thread."""

    def __init__(self, store: Store, parameters: ParameterService) -> None:
        self._store = store
        self._parameters = parameters

    def run(
        self,
        kind: str,
        session_ids: Sequence[int],
        parameter_set_id: int | None = None,
        *,
        mpe_mm: float | Mapping[str, float] | None = None,
        procedure: str | None = None,
        **options: Any,
    ) -> VerificationRecord:
        """Run test `kind` on the sessions (VerificationError escapes, a 422)."""
        if kind not in TESTS:
            raise InvalidInputError(f"unknown verification {kind!r}; known: {', '.join(TESTS)}")
        ids = list(dict.fromkeys(session_ids))
        plan = None if procedure is None else plan_named(procedure, kind)
        if kind in SINGLE_SESSION and len(ids) != 1 and plan is None:
            raise InvalidInputError(
                f"the {kind} test takes exactly one session, got {len(ids)} (name a procedure "
                "to test several positions)"
            )
        if parameter_set_id is None:
            parameter_set_id, parameters = self._parameters.active()
        else:
            parameters = self._parameters.parameter_set(parameter_set_id)
        measured = [self._measured(kind, session_id, parameters) for session_id in ids]
        if kind in SINGLE_SESSION:
            figures = worst([TESTS[kind]([one], options) for one in measured])
            if len(measured) == 1:
                figures.pop("positions")
        else:
            figures = TESTS[kind](measured, options)
        status = None if plan is None else plan_status(plan, _counts(kind, measured))
        result = {
            **figures,
            **judge(figures, mpe_mm, status),
            "session_ids": ids,
            "parameter_set_id": parameter_set_id,
            "point_ids": {str(s.id): [p.id for p in points] for s, points, _ in measured},
        }
        return self._store.add_verification(ids[0], parameter_set_id, kind, result)

    def _measured(
        self, kind: str, session_id: int, parameters: ParameterSet
    ) -> tuple[Session, list[StoredPoint], np.ndarray]:
        session, points = load_session(self._store, session_id)
        if session.kind not in SESSION_KINDS[kind]:
            raise InvalidInputError(
                f"the {kind} test needs a session of kind {' or '.join(SESSION_KINDS[kind])}; "
                f"session {session_id} is of kind {session.kind!r}"
            )
        return session, points, probe_points(parameters, joint_angles(points))

    def record(self, verification_id: int) -> VerificationRecord:
        record = self._store.verification(verification_id)
        if record is None:
            raise NotFoundError(f"verification {verification_id} does not exist")
        return record

    def records(
        self, session_id: int | None = None, after: int = 0, limit: int | None = None
    ) -> list[VerificationRecord]:
        """The verifications above id `after` (at most `limit`), or only those that used
        `session_id` (as any of their sessions)."""
        if session_id is not None and self._store.session(session_id) is None:
            raise NotFoundError(f"session {session_id} does not exist")
        return self._store.verifications(session_id, after, limit)


def session_ids_of(record: VerificationRecord) -> list[int]:
    return list(record.result.get("session_ids", [record.session_id]))
