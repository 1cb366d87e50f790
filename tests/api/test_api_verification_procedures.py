"""Verifications as procedures over HTTP: MPE and pass/fail, SPAT ranges, the standards' plans."""

from __future__ import annotations

from typing import Any

import httpx
import pytest
from api_helpers import problem
from artefact_helpers import record, upload, verify

from aacmm_daemon.kinematics import paper_truth

CONES_MM = ([650, 100, 20], [500, -250, 150], [400, 200, 300])


@pytest.fixture(scope="module")
def truth_id(emulated: Any) -> int:
    with emulated.client() as http:
        return upload(http, paper_truth().to_dict())


def test_spat_gains_ranges_and_mpe_decides_pass(http: httpx.Client, truth_id: int) -> None:
    cone = record(http, "spat", kind="cone", position_mm=CONES_MM[0], count=10, seed=3)
    plain = verify(http, "spat", cone)
    assert "pass" not in plain and "mpe_mm" not in plain
    for axis in "xyz":
        assert plain["range_mm"][axis] == pytest.approx(2 * plain["half_range_mm"][axis])
    assert plain["two_delta_max_mm"] == pytest.approx(2 * plain["max_radial_mm"])
    failing = verify(http, "spat", cone, mpe_mm=0.1)
    assert failing["pass"] is False and failing["mpe_mm"] == 0.1
    assert failing["checks"][0]["figure"] == "two_delta_max_mm"
    passing = verify(http, "spat", cone, parameter_set_id=truth_id, mpe_mm=0.01)
    assert passing["pass"] is True


def test_a_plan_says_which_part_is_missing_and_keeps_the_worst_position(
    http: httpx.Client, truth_id: int
) -> None:
    cones = [
        record(http, f"spat {k}", kind="cone", position_mm=p, count=10, seed=k)
        for k, p in enumerate(CONES_MM[:2])
    ]
    body = {"procedure": "asme-b89.4.22-spat", "mpe_mm": 10.0}
    partial = verify(http, "spat", *cones, **body)
    assert partial["procedure"]["complete"] is False and partial["pass"] is False
    assert partial["procedure"]["missing"] == ["1 more position(s): the plan needs 3, 2 measured"]
    worst = max(p["two_delta_max_mm"] for p in partial["positions"])
    assert partial["two_delta_max_mm"] == worst and len(partial["positions"]) == 2
    third = record(http, "spat 2", kind="cone", position_mm=CONES_MM[2], count=10, seed=2)
    complete = verify(http, "spat", *cones, third, parameter_set_id=truth_id, **body)
    assert complete["procedure"]["complete"] is True and complete["pass"] is True

    sphere = {"kind": "sphere", "center_mm": [700, 0, 100], "diameter_mm": 25.4}
    one = record(http, "sphere", **sphere, count=25)
    probing = verify(http, "sphere", one, procedure="iso10360-12-probing", mpe_mm=1.0)
    assert probing["procedure"]["missing"] == ["1 more position(s): the plan needs 2, 1 measured"]
    assert {c["figure"] for c in probing["checks"]} == {"p_form_mm", "p_size_mm"}
    articulations = [record(http, f"art {i}", **sphere, count=4, seed=i) for i in range(5)]
    l_dia = verify(http, "location", *articulations, procedure="iso10360-12-l-dia")
    assert "pass" not in l_dia and l_dia["procedure"]["missing"] == [
        f"position {k}: 1 more points (4 of 5)" for k in range(1, 6)
    ]


def test_bad_mpe_and_procedures_are_422(http: httpx.Client) -> None:
    cone = record(http, "cone", kind="cone", position_mm=CONES_MM[0], count=4, seed=9)
    for body in (
        {"mpe_mm": -1.0},
        {"mpe_mm": {"p_form_mm": 0.1}},
        {"procedure": "iso10360-12-e-uni"},
        {"procedure": "nonsense"},
    ):
        response = http.post("/v1/verifications", json={"kind": "spat", "session_id": cone, **body})
        problem(response, 422)
