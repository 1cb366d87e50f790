"""Every documented bad input raises CalibrationError with a technician's message, on a
non-paper arm; none may escape as another exception."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import reference_dh as ref
from bridge import geometry_of, parameter_set
from geometries import FAMILIES, perturbed, uniform_poses

from aacmm_daemon.kinematics import (
    CalibrationError,
    ObservationSet,
    analyse_identifiability,
    identify,
)

FAMILY = FAMILIES["faro-like"]
NOMINAL = parameter_set(FAMILY.geometry)
TRUTH = perturbed(FAMILY, 7)
Q = uniform_poses(2, 30)
POINTS = ref.points(TRUTH, Q)


def _with(table: np.ndarray, row: int, column: int, value: float) -> np.ndarray:
    changed = table.copy()
    changed[row, column] = value
    return changed


def _repeated(q: np.ndarray) -> np.ndarray:
    changed = q.copy()
    changed[7] = changed[3] + 360.0
    return changed


SEAT: dict[str, Any] = {"id": "cone-A", "q_deg": Q[:5].tolist()}
UNKNOWN_SEAT = {
    "fixed_points": [SEAT],
    "distances": [{"between": ["cone-A", "cone-B"], "length_mm": 500.0}],
}
CASES: dict[str, tuple[Callable[[], object], str]] = {
    "nan reference": (
        lambda: identify(NOMINAL, Q, _with(POINTS, 3, 1, np.nan)),
        r"pose 4: reference coordinate y is not a finite number",
    ),
    "nan reference in an observation set": (
        lambda: identify(
            NOMINAL,
            observations={"reference_points": [{"q_deg": Q[0].tolist(), "xyz_mm": [np.nan, 0, 0]}]},
        ),
        r"pose 1: reference coordinate x is not a finite number",
    ),
    "inf joint angle": (
        lambda: identify(NOMINAL, _with(Q, 4, 2, np.inf), POINTS),
        r"pose 5: joint angle q3 is not a finite number",
    ),
    "duplicate poses a turn apart": (
        lambda: identify(NOMINAL, _repeated(Q), POINTS),
        r"poses 4 and 8 are the same articulation",
    ),
    "7 poses for 23 identifiable parameters": (
        lambda: identify(NOMINAL, Q[:7], POINTS[:7]),
        r"fewer than the 23 identifiable parameters: capture at least 8 poses",
    ),
    "unknown name in free": (
        lambda: identify(NOMINAL, Q, POINTS, free=["a1", "theta7"]),
        r"unknown parameter name\(s\) in the free list: 'theta7'",
    ),
    "unknown name in the analysis": (
        lambda: analyse_identifiability(NOMINAL, Q, ["a1", "gamma1"]),
        r"unknown parameter names: gamma1; known names are",
    ),
    "distance to an unknown seat": (
        lambda: identify(NOMINAL, observations=UNKNOWN_SEAT),
        r"distances\[0\]: 'cone-B' is not a fixed point of this set",
    ),
    "distance to an unknown seat, parsed alone": (
        lambda: ObservationSet.from_dict(UNKNOWN_SEAT),
        r"'cone-B' is not a fixed point",
    ),
}


@pytest.mark.parametrize("case", CASES)
def test_bad_input_is_explained(case: str) -> None:
    call, message = CASES[case]
    with pytest.raises(CalibrationError, match=message):
        call()


@pytest.mark.parametrize("free", [ref.PAPER_FREE, ref.NAMES])
@pytest.mark.parametrize("joint", range(1, 7))
@pytest.mark.parametrize("family", ["faro-like", "random-3", "parallel-4-5-6"])
def test_a_joint_that_never_moves_is_named_or_harmless(
    family: str, joint: int, free: tuple[str, ...]
) -> None:
    """Joint 1 still is harmless (the base frame is defined by its axis, not found from its
    motion); any other joint held merges two links, and the refusal must name a parameter
    and the still joint."""
    truth = perturbed(FAMILIES[family], 7)
    q = uniform_poses(2, 30)
    q[:, joint - 1] = 12.5
    nominal = parameter_set(FAMILIES[family].geometry)
    try:
        result = identify(nominal, q, ref.points(truth, q), free=list(free))
    except CalibrationError as error:
        text = str(error)
        subject = text.split(":")[0].replace(",", " ").replace("(", " ").replace(")", " ")
        assert set(subject.split()) & set(ref.NAMES), text
        assert f"{joint} (0°)" in text, text
        return
    assert joint == 1
    fresh = uniform_poses(3, 40)
    found = ref.points(geometry_of(result.parameters), fresh)
    assert np.abs(found - ref.points(truth, fresh)).max() <= 1e-9
