"""The calibration report's body: its points written by orjson only where that is exact."""

from __future__ import annotations

import json
import math
from typing import Any

import pydantic_core
import pytest

from aacmm_daemon.api.routes.calibrations import _with_points


def _entry(k: int, **changes: Any) -> dict[str, Any]:
    return {
        "index": k,
        "session_id": 2,
        "point_id": 100 + k,
        "residual_mm": [0.1 * k, -0.0, 5e-324],
        "weight": 1.0,
        "outlier": False,
        "standardised": 1e300 / (k + 1),
        **changes,
    }


def _as_before(body: dict[str, Any], points: Any) -> bytes:
    """What the route wrote before: the whole body through pydantic."""
    return pydantic_core.to_json({**body, "points": points})


@pytest.mark.parametrize(
    "points",
    [
        [_entry(k) for k in range(30)],
        [],
        [_entry(0, session_id=None, point_id=None)],
        [_entry(0, note="null")],
        [_entry(0, weight=math.nan)],
        [_entry(0, standardised=-math.inf)],
        [_entry(0, point_id=2**70)],
    ],
    ids=["labelled", "none", "unlabelled", "a null string", "nan", "infinity", "big int"],
)
@pytest.mark.parametrize("where", ["first", "middle", "last", "alone"])
def test_the_body_is_byte_for_byte_what_pydantic_writes(points: Any, where: str) -> None:
    head = {"id": 3, "rank": 23, "operator": '"points": null'}
    tail = {"covariance": None, "predicted_error_mm": {"rms": 1e-3}}
    body = {
        "first": {"points": [], **head, **tail},
        "middle": {**head, "points": [], **tail},
        "last": {**head, **tail, "points": []},
        "alone": {"points": []},
    }[where]
    written = _with_points(body, points)
    assert written == _as_before(body, points)
    if not any(isinstance(v, float) and not math.isfinite(v) for p in points for v in p.values()):
        assert list(json.loads(written)) == list(body)
