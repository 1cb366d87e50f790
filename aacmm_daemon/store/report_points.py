"""A calibration report's per-point entries stored as columns of numbers, not as JSON text.

A 2,000-point report is 390 kB of JSON, 94 % of it the `points` list, whose key names repeat
in every entry; the commit that makes it durable writes (and fsyncs) every byte, and a read
parses every byte again. As columns (int64 ids, float64 residuals and figures, one byte per
outlier flag) the points take 130 kB and are written and read with one numpy call per column.
Only entries of exactly the shape a calibration writes are stored so, and only with finite
numbers; anything else stays in the JSON, which refuses NaN and Infinity as before.
"""

from __future__ import annotations

from itertools import chain
from operator import itemgetter
from typing import Any

import numpy as np

from aacmm_daemon.store.errors import StoreError

KEYS = ("index", "session_id", "point_id", "residual_mm", "weight", "outlier", "standardised")
"""An entry's keys, in the report's order (the order a read gives back)."""

FORMAT = b"\x01"
"""First byte of the column format, so another layout can be told apart later."""

_ROW_BYTES = 3 * 8 + 5 * 8 + 1
_ENTRY = itemgetter(*KEYS)
_KEY_LIST = list(KEYS)


def _only(items: Any, kind: type) -> bool:
    """Whether every item is exactly of `kind` (bool is not an int here, nor int a float)."""
    return set(map(type, items)) == {kind}


def encode(points: Any) -> bytes | None:
    """The entries as columns, or None when they are not all of the calibration's shape."""
    if type(points) is not list or not points or not _only(points, dict):
        return None
    if not all(map(_KEY_LIST.__eq__, map(list, points))):
        return None
    index, session, point, residual, weight, outlier, standardised = zip(
        *map(_ENTRY, points), strict=True
    )
    if not (_only(residual, list) and set(map(len, residual)) == {3}):
        return None
    numbers = (*chain.from_iterable(residual), *weight, *standardised)
    if not (_only(numbers, float) and _only(outlier, bool)):
        return None
    if not all(_only(column, int) for column in (index, session, point)):
        return None
    try:
        ids = np.array((index, session, point), dtype="<i8")
    except OverflowError:
        return None
    floats = np.array(numbers, dtype="<f8")
    if not np.isfinite(floats).all():
        return None
    return b"".join((FORMAT, ids.tobytes(), floats.tobytes(), bytes(outlier)))


def decode(packed: bytes) -> list[dict[str, Any]]:
    """The entries `encode` stored, equal to the ones it was given (key order included)."""
    count, rest = divmod(len(packed) - len(FORMAT), _ROW_BYTES)
    if packed[: len(FORMAT)] != FORMAT or rest:
        raise StoreError("stored report points are not in a format this program knows: damaged")
    ids = np.frombuffer(packed, "<i8", 3 * count, len(FORMAT)).reshape(3, count).tolist()
    floats = np.frombuffer(packed, "<f8", 5 * count, len(FORMAT) + 24 * count)
    residuals = floats[: 3 * count].reshape(count, 3).tolist()
    weights = floats[3 * count : 4 * count].tolist()
    standardised = floats[4 * count :].tolist()
    outliers = [flag == 1 for flag in packed[len(FORMAT) + 64 * count :]]
    return [
        {
            "index": i,
            "session_id": s,
            "point_id": p,
            "residual_mm": r,
            "weight": w,
            "outlier": o,
            "standardised": t,
        }
        for i, s, p, r, w, o, t in zip(
            *ids, residuals, weights, outliers, standardised, strict=True
        )
    ]
