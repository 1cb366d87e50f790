"""The report's per-point entries held as columns: the same entries as the dicts, read-only."""

from __future__ import annotations

import copy
import json
import pickle

import numpy as np
import pydantic_core
import pytest

from aacmm_daemon.kinematics import ParameterSet, identify, paper_truth, probe_points
from aacmm_daemon.kinematics.point_residuals import KEYS, PointResiduals

NOMINAL = ParameterSet.nominal()


@pytest.fixture(scope="module")
def result() -> object:
    """60 seeded noisy points, two of them blunders (so there are outliers to list)."""
    rng = np.random.default_rng(11)
    q = 180.0 - rng.uniform(0.0, 360.0, (60, 6))
    reference = probe_points(paper_truth(), q) + rng.normal(0.0, 0.005, (60, 3))
    reference[[7, 41]] += [[0.8, 0.0, 0.0], [0.0, 0.0, -1.1]]
    return identify(NOMINAL, q, reference)


def test_the_columns_are_the_entries_of_the_report(result: object) -> None:
    points = result.to_dict()["points"]  # type: ignore[attr-defined]
    columns = result.to_dict(point_columns=True)["points"]  # type: ignore[attr-defined]
    assert type(points) is list and isinstance(columns, PointResiduals)
    assert list(columns) == points and columns == points and points == columns
    assert [list(entry) for entry in columns] == [list(KEYS)] * 60
    assert [[type(v) for v in e.values()] for e in columns] == [
        [type(v) for v in e.values()] for e in points
    ]
    assert columns.tolist() == points and len(columns) == 60
    assert json.dumps(points) == json.dumps(columns.tolist())
    as_json = pydantic_core.to_json(columns, fallback=lambda item: item.tolist())
    assert as_json == pydantic_core.to_json(points)


def test_indexing_is_a_list_s(result: object) -> None:
    points = result.points  # type: ignore[attr-defined]
    columns = result.to_dict(point_columns=True)["points"]  # type: ignore[attr-defined]
    for k in (0, 7, 59, -1, -60):
        assert columns[k] == points[k]
        assert [type(v) for v in columns[k].values()] == [type(v) for v in points[k].values()]
    assert columns[3:9] == points[3:9] and columns[::-7] == points[::-7]
    for k in (60, -61):
        with pytest.raises(IndexError):
            columns[k]
    assert [e["index"] for e in columns.flagged()] == [7, 41]
    assert list(reversed(columns)) == points[::-1] and columns.index(points[5]) == 5


def test_labelling_gives_new_entries_and_the_columns_cannot_be_changed(result: object) -> None:
    columns = result.to_dict(point_columns=True)["points"]  # type: ignore[attr-defined]
    labelled = columns.labelled([4] * 60, range(100, 160))
    assert [(e["session_id"], e["point_id"]) for e in labelled[:2]] == [(4, 100), (4, 101)]
    assert columns[0]["session_id"] is None and labelled != columns
    entry = labelled[0]
    entry["weight"] = -1.0
    assert labelled[0]["weight"] != -1.0, "an entry is a fresh dict"
    with pytest.raises(ValueError, match="read-only"):
        labelled.columns()["weight"][0] = -1.0
    with pytest.raises(ValueError, match="one value per point"):
        columns.labelled([4] * 59, range(59))
    assert pickle.loads(pickle.dumps(labelled)) == labelled == copy.deepcopy(labelled)
    assert labelled != tuple(labelled) and labelled != "points"
