"""What each session kind measures, and how its points map onto its artefact.

A length-bar session needs to know which end each point touched. No label is needed for that:
the two seats are the bar's length apart (hundreds of mm), while even an uncalibrated arm errs
by a few mm, so the points fall into two groups along the bar. The group holding the first
point is `ends[0]`; a session whose points do not form two such groups is refused, so a stray
trigger is never silently counted as an end.
"""

from __future__ import annotations

from collections.abc import Mapping, Sized
from dataclasses import dataclass
from typing import Any

import numpy as np

from aacmm_daemon.services.errors import InvalidInputError
from aacmm_daemon.store import Probe, Session

REFERENCE_KINDS = ("free", "reference")
SEAT_KINDS = ("cone", "spat")
BAR_KINDS = ("length_bar",)
SPHERE_KINDS = ("sphere", "location")

BAR_TOLERANCE = 0.1
"""The end groups must be the bar's length apart within this fraction, each no wider."""


def complete_artefact(
    kind: str, artefact: Mapping[str, Any] | None, active_probe: Probe | None
) -> dict[str, Any] | None:
    """The artefact as stored: a sphere's ball diameter defaults to the active probe's, and the
    radius the ball centres lie on (sphere radius + ball radius) is written down with it."""
    if artefact is None or kind not in SPHERE_KINDS:
        return None if artefact is None else dict(artefact)
    completed = dict(artefact)
    if completed.get("ball_diameter_mm") is None:
        if active_probe is None:
            raise InvalidInputError(
                "artefact.ball_diameter_mm: give the probe ball diameter (mm), or activate a "
                "probe of the library so that its ball diameter is used"
            )
        completed["ball_diameter_mm"] = active_probe.ball_diameter_mm
    completed["center_radius_mm"] = (completed["diameter_mm"] + completed["ball_diameter_mm"]) / 2
    return completed


def artefact_of(session: Session) -> dict[str, Any]:
    """The session's artefact, which every artefact kind has (checked when it was created)."""
    if session.artefact is None:
        raise InvalidInputError(
            f"session {session.id} ({session.kind}) has no artefact, so its points cannot be "
            "used: create a new session with the artefact"
        )
    return session.artefact


def require_points(session: Session, points: Sized, minimum: int) -> None:
    if len(points) < minimum:
        name = artefact_of(session).get("id")
        raise InvalidInputError(
            f"session {session.id} ({session.kind} {name}) has {len(points)} point(s), at "
            f"least {minimum} are needed"
        )


@dataclass(frozen=True)
class BarEnds:
    """Indices (in capture order) of the points at each end, and the ends' ids."""

    ids: tuple[str, str]
    first: np.ndarray
    second: np.ndarray


def bar_ends(session: Session, xyz_mm: np.ndarray) -> BarEnds:
    """Split a length-bar session's points (N, 3 mm, capture order) into its two ends."""
    artefact = artefact_of(session)
    length = float(artefact["length_mm"])
    ids = (str(artefact["ends"][0]), str(artefact["ends"][1]))
    what = f"session {session.id} (length bar {artefact['id']}, {length:g} mm)"
    if len(xyz_mm) < 2:
        raise InvalidInputError(f"{what}: touch both ends of the bar (it has {len(xyz_mm)} point)")
    centred = xyz_mm - xyz_mm.mean(axis=0)
    along = centred @ np.linalg.svd(centred, full_matrices=False)[2][0]
    order = np.argsort(along, kind="stable")
    cut = int(np.argmax(np.diff(along[order]))) + 1
    low, high = np.sort(order[:cut]), np.sort(order[cut:])
    first, second = (low, high) if low[0] == 0 else (high, low)
    means = [xyz_mm[group].mean(axis=0) for group in (first, second)]
    separation = float(np.linalg.norm(means[0] - means[1]))
    spread = max(
        float(np.linalg.norm(xyz_mm[group] - mean, axis=1).max())
        for group, mean in zip((first, second), means, strict=True)
    )
    if abs(separation - length) > BAR_TOLERANCE * length or spread > BAR_TOLERANCE * length:
        raise InvalidInputError(
            f"{what}: the points do not form two groups, one at each end: the best split gives "
            f"groups {separation:.1f} mm apart, up to {spread:.1f} mm wide. Delete stray "
            "points, check length_mm, or touch only the two seats"
        )
    return BarEnds(ids, first, second)
