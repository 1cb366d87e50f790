"""ObservationSet: the observation-set JSON, its uncertainties, and every bad-input message."""

from __future__ import annotations

import copy
import json
import math
from typing import Any

import numpy as np
import pytest

from aacmm_daemon.kinematics import (
    DEFAULT_UNCERTAINTY_MM,
    CalibrationError,
    FixedPoints,
    ObservationSet,
    ParameterSet,
    ReferencePoints,
    Spheres,
    identify,
)

POSES = [[10.0 * k, 20.0, -30.0, 40.0 + k, 50.0, 60.0] for k in range(4)]


def full_document() -> dict[str, Any]:
    return {
        "name": "Tuesday",
        "reference_points": [
            {"q_deg": POSES[0], "xyz_mm": [1.0, 2.0, 3.0]},
            {"q_deg": POSES[1], "xyz_mm": [4.0, 5.0, 6.0], "uncertainty_mm": 0.02},
        ],
        "fixed_points": [
            {"id": "cone-A", "q_deg": POSES[:3]},
            {"id": "cone-B", "q_deg": POSES, "uncertainty_mm": 0.003},
        ],
        "distances": [{"between": ["cone-A", "cone-B"], "length_mm": 600.004}],
        "spheres": [{"id": "S1", "center_radius_mm": 15.7, "q_deg": POSES}],
        "uncertainty_mm": {"length": 0.0005},
    }


def test_round_trip_keeps_every_kind_and_uncertainty() -> None:
    observations = ObservationSet.from_dict(full_document())
    assert observations.kinds == ("reference_points", "fixed_points", "distances", "spheres")
    assert observations.describe() == (
        "2 reference points, 7 touches of 2 fixed points, 1 distance, 4 points on 1 sphere"
    )
    assert observations.poses == 13
    assert observations.uncertainty_mm == {**DEFAULT_UNCERTAINTY_MM, "length": 0.0005}
    assert observations.unit_mm == DEFAULT_UNCERTAINTY_MM["seat"]  # most equations: 21
    document = observations.to_dict()
    assert document["name"] == "Tuesday"
    assert document["fixed_points"][1]["uncertainty_mm"] == 0.003
    assert "uncertainty_mm" not in document["fixed_points"][0]
    assert document["reference_points"][1]["uncertainty_mm"] == 0.02
    again = ObservationSet.from_dict(json.loads(json.dumps(document, allow_nan=False)))
    assert again.to_dict() == document


def test_blocks_weigh_each_kind_by_its_uncertainty(nominal: ParameterSet) -> None:
    blocks = ObservationSet.from_dict(full_document()).blocks()
    assert [type(b) for b in blocks] == [ReferencePoints, FixedPoints, Spheres]
    reference, seats, sphere = blocks
    assert seats.kind == "fixed_points+distances" and sphere.kind == "spheres"
    assert seats.nuisance_names[:3] == ("cone-A.x", "cone-A.y", "cone-A.z")
    residuals, _, own = seats.linearise(nominal, seats.nuisance_start(nominal))
    # Rows are scaled by unit / uncertainty (the unit is the seats' 5 µm): 1 for cone-A,
    # 5/3 for cone-B, 10 for the 0.5 µm length.
    scales = -own[: 3 * seats.poses].sum(axis=1)
    assert scales[:3] == pytest.approx([1.0] * 3)
    assert scales[3 : seats.poses] == pytest.approx([5.0 / 3.0] * 4)
    assert np.linalg.norm(own[-1]) == pytest.approx(10.0 * math.sqrt(2.0))
    assert residuals.shape == (seats.equations,) == (3 * 7 + 1,)
    assert reference.equations == 6 and sphere.equations == 4


def _without(document: dict[str, Any], *kinds: str) -> dict[str, Any]:
    return {k: v for k, v in document.items() if k not in kinds}


def _edit(path: str, value: Any) -> dict[str, Any]:
    document = copy.deepcopy(full_document())
    *parents, last = path.split(".")
    target: Any = document
    for key in parents:
        target = target[int(key)] if key.isdigit() else target[key]
    if value is KeyError:
        del target[int(last) if last.isdigit() else last]
    else:
        target[int(last) if last.isdigit() else last] = value
    return document


@pytest.mark.parametrize(
    ("document", "message"),
    [
        ([], r"expected a JSON object with reference_points"),
        ({}, r"the observation set is empty: it needs reference points, fixed points"),
        ({"fixed_points": []}, r"the observation set is empty"),
        (
            _edit("distances.0.between", ["cone-A", "cone-X"]),
            r"distances\[0\]: 'cone-X' is not a fixed point of this set \(fixed points: "
            r"cone-A, cone-B\)",
        ),
        (
            _without(_edit("distances.0.between", ["A", "B"]), "fixed_points"),
            r"'A' is not a fixed point of this set \(fixed points: none\)",
        ),
        (
            _edit("fixed_points.0.q_deg", POSES[:2]),
            r"fixed_points\[0\]: fixed point 'cone-A' has 2 articulation\(s\), fewer than the 3 "
            r"needed: seat the probe in the cone in more",
        ),
        (
            _edit("fixed_points.1.q_deg", [POSES[0], POSES[1], [math.nan, 0, 0, 0, 0, 0]]),
            r"fixed_points\[1\]: fixed point 'cone-B': pose 3: joint angle q1 is not a finite "
            r"number \(nan\)",
        ),
        (
            _edit("spheres.0.q_deg", [*POSES[:3], [0, 0, math.inf, 0, 0, 0]]),
            r"sphere 'S1': pose 4: joint angle q3 is not a finite number \(inf\)",
        ),
        (
            _edit("reference_points.1.xyz_mm", [1.0, math.nan, 2.0]),
            r"reference points: pose 2: reference coordinate y is not a finite number",
        ),
        (
            _edit("fixed_points.0.q_deg", [POSES[0], POSES[1], POSES[0]]),
            r"fixed point 'cone-A': poses 1 and 3 are the same articulation",
        ),
        (_edit("fixed_points.1.id", "S1"), r"the id\(s\) 'S1' name more than one"),
        (_edit("fixed_points.0.id", ""), r"fixed_points\[0\]: fixed point: the id must be"),
        (_edit("fixed_points.0.q_deg", KeyError), r"fixed_points\[0\]: missing 'q_deg'"),
        (
            _edit("fixed_points.0.q_deg", [[0, 0, 0, 0, 0]]),
            r"fixed_points\[0\].q_deg\[0\]: expected a list of 6 numbers",
        ),
        (_edit("fixed_points.0", "cone-A"), r"fixed_points\[0\]: expected an object"),
        (_edit("fixed_points", {"id": "A"}), r"'fixed_points' must be a list"),
        (_edit("distances.0.length_mm", -600), r"length_mm must be a positive, finite number"),
        (_edit("distances.0.length_mm", True), r"length_mm must be a number of mm, got True"),
        (_edit("distances.0.between", ["cone-A", "cone-A"]), r"both ends are the same"),
        (_edit("distances.0.between", "cone-A"), r"'between' must name two fixed points"),
        (_edit("spheres.0.center_radius_mm", 0), r"sphere 'S1': center_radius_mm must be"),
        (
            _edit("spheres.0.q_deg", POSES[:3]),
            r"sphere 'S1' has 3 articulation\(s\), fewer than the 4 needed: probe more points",
        ),
        (_edit("uncertainty_mm", {"bar": 0.001}), r"unknown kind\(s\) 'bar'; known kinds are"),
        (_edit("uncertainty_mm", 0.001), r"uncertainty_mm must be an object"),
        (_edit("uncertainty_mm.seat", -1), r"uncertainty_mm.seat: uncertainty_mm must be"),
        (_edit("spheres.0.uncertainty_mm", math.nan), r"sphere 'S1': uncertainty_mm must be"),
        (
            _edit("reference_points.0.uncertainty_mm", 0),
            r"reference_points\[0\]: uncertainty_mm must be a positive",
        ),
    ],
)
def test_bad_documents_are_explained(document: Any, message: str) -> None:
    with pytest.raises(CalibrationError, match=message):
        ObservationSet.from_dict(document)


def test_identify_refuses_mixed_or_wrong_input(
    nominal: ParameterSet, document: dict[str, Any]
) -> None:
    q = np.array(POSES)
    with pytest.raises(CalibrationError, match="not both"):
        identify(nominal, q, q[:, :3], observations=document)
    with pytest.raises(CalibrationError, match="state uncertainty_mm per kind or per item"):
        identify(nominal, observations=document, weights=np.ones(3))
    with pytest.raises(CalibrationError, match=r"must be an observation set .* got list"):
        identify(nominal, observations=[document])
    with pytest.raises(CalibrationError, match="nothing to calibrate from"):
        identify(nominal)
    with pytest.raises(CalibrationError, match=r"validation must be a pair .* or an observation"):
        identify(nominal, observations=document, validation=3)
    few = {"fixed_points": document["fixed_points"][:2], "distances": []}
    few["fixed_points"] = [{**p, "q_deg": p["q_deg"][:4]} for p in few["fixed_points"]]
    with pytest.raises(
        CalibrationError,
        match=r"8 touches of 2 fixed points give 24 equations, fewer than the 20 identifiable "
        r"parameters plus 6 artefact coordinates",
    ):
        identify(nominal, observations=few)
