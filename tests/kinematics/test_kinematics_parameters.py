"""ParameterSet: the docs/interfaces.md JSON, its round trip and its validation."""

from __future__ import annotations

import json

import numpy as np
import pytest

from aacmm_daemon.kinematics import (
    PAPER_PARAMETERS,
    PAPER_TABLE2_ERRORS,
    PARAMETER_NAMES,
    ParameterSet,
    ParameterSetError,
    paper_truth,
)

DOCUMENTED_EXAMPLE = {
    "model": "dh",
    "joints": [
        {"a_mm": 0, "d_mm": 376, "theta_deg": 0, "alpha_deg": -90},
        {"a_mm": 62, "d_mm": 0, "theta_deg": 0, "alpha_deg": -90},
        {"a_mm": 0, "d_mm": 751, "theta_deg": 0, "alpha_deg": -90},
        {"a_mm": 62, "d_mm": 0, "theta_deg": 0, "alpha_deg": -90},
        {"a_mm": 0, "d_mm": 500, "theta_deg": 0, "alpha_deg": -90},
        {"a_mm": 0, "d_mm": 15, "theta_deg": 0, "alpha_deg": 90},
    ],
    "probe_mm": [0, 0, 98],
}


def test_names() -> None:
    assert len(PARAMETER_NAMES) == 27
    assert len(PAPER_PARAMETERS) == 25
    assert set(PARAMETER_NAMES) - set(PAPER_PARAMETERS) == {"probe_x", "probe_y"}


def test_nominal_is_table_1() -> None:
    assert ParameterSet.nominal() == ParameterSet.from_dict(DOCUMENTED_EXAMPLE)


def test_round_trip_keeps_values_and_extras() -> None:
    document = {**DOCUMENTED_EXAMPLE, "name": "arm 7", "id": 3}
    document["probe_mm"] = [0.125, -1.5, 98.25]
    parameters = ParameterSet.from_dict(document)
    text = json.dumps(parameters.to_dict())
    again = ParameterSet.from_json(text)
    assert again == parameters
    assert again.extras == {"name": "arm 7", "id": 3}
    assert again.to_dict()["probe_mm"] == [0.125, -1.5, 98.25]


def test_values_with_values_and_offset() -> None:
    nominal = ParameterSet.nominal()
    assert nominal.values(["d3", "alpha6", "probe_z"]).tolist() == [751.0, 90.0, 98.0]
    moved = nominal.with_values({"a2": 62.5, "probe_y": 1.0})
    assert moved.value("a2") == 62.5 and moved.value("probe_y") == 1.0
    assert nominal.offset({"theta3": 0.1}).value("theta3") == pytest.approx(0.1)
    with pytest.raises(ParameterSetError, match="unknown parameter 'a7'"):
        nominal.value("a7")


def test_paper_truth_is_table_2() -> None:
    nominal, truth = ParameterSet.nominal(), paper_truth()
    deltas = truth.values() - nominal.values()
    expected = np.array([PAPER_TABLE2_ERRORS.get(n, 0.0) for n in PARAMETER_NAMES])
    assert np.allclose(deltas, expected, atol=1e-12)


def _joints(**change: object) -> dict:
    document = json.loads(json.dumps(DOCUMENTED_EXAMPLE))
    document["joints"][2].update(change)
    return document


@pytest.mark.parametrize(
    ("document", "message"),
    [
        ([], "JSON object"),
        ({**DOCUMENTED_EXAMPLE, "model": "hayati"}, "only 'dh'"),
        ({**DOCUMENTED_EXAMPLE, "joints": DOCUMENTED_EXAMPLE["joints"][:5]}, "list of 6"),
        ({**DOCUMENTED_EXAMPLE, "probe_mm": [0, 98]}, "probe_mm"),
        ({**DOCUMENTED_EXAMPLE, "probe_mm": [0, "x", 98]}, r"probe_mm\[1\]"),
        (_joints(d_mm="751"), r"joints\[3\].d_mm: expected a number"),
        (_joints(a_mm=True), "expected a number"),
        (_joints(alpha_deg=float("nan")), "must be finite"),
        ({"model": "dh", "joints": [{"a_mm": 0}] * 6, "probe_mm": [0, 0, 1]}, "missing 'd_mm'"),
    ],
)
def test_invalid_documents(document: object, message: str) -> None:
    with pytest.raises(ParameterSetError, match=message):
        ParameterSet.from_dict(document)  # type: ignore[arg-type]


def test_invalid_json_text() -> None:
    with pytest.raises(ParameterSetError, match="not valid JSON"):
        ParameterSet.from_json("{")
