"""A calibration report's per-point entries stored as columns of numbers, not as JSON text.

A 2,000-point report is 390 kB of JSON, 94 % of it the `points` list, whose key names repeat
in every entry; the commit that makes it durable writes (and fsyncs) every byte, and a read
parses every byte again. As columns (int64 ids, float64 residuals and figures, one byte per
outlier flag) the points take 130 kB and are written and read with one numpy call per column.
Only entries of exactly the shape a calibration writes are stored so, and only with finite
numbers; anything else stays in the JSON, which refuses NaN and Infinity as before. Entries
may come as dicts or already as columns (`PointColumns`: what the calibration service hands
over), which are written as they are.
"""

from __future__ import annotations

from collections.abc import Mapping
from itertools import chain
from operator import itemgetter
from typing import Any, Protocol, cast, runtime_checkable

import numpy as np

from aacmm_daemon.store.errors import StoreError

KEYS = ("index", "session_id", "point_id", "residual_mm", "weight", "outlier", "standardised")
"""An entry's keys, in the report's order (the order a read gives back)."""

FORMAT = b"\x01"
"""First byte of the column format, so another layout can be told apart later."""

_ROW_BYTES = 3 * 8 + 5 * 8 + 1
_ENTRY = itemgetter(*KEYS)
_KEY_LIST = list(KEYS)
_DTYPES = dict(zip(KEYS, map(np.dtype, ("i8", "i8", "i8", "f8", "f8", "?", "f8")), strict=True))
"""A column's dtype, exactly, when the entries come as columns."""
_TYPES = [int, int, int, list, float, bool, float]
"""An entry's value types, exactly (bool is not an int here, nor an int a float)."""


@runtime_checkable
class PointColumns(Protocol):
    """Entries already held as columns (kinematics' PointResiduals): arrays by entry key."""

    def columns(self) -> Mapping[str, np.ndarray | None]: ...


def encode(points: Any) -> bytes | None:
    """The entries as columns, or None when they are not all of the calibration's shape.

    Entries given as columns are written as they are (0.05 ms for 2,000, not 2). For dicts,
    every check is one pass in C over all entries (keys in order, then value types), not
    Python code per entry: 2 ms for 2,000 entries, about what writing them as JSON took.
    """
    if isinstance(points, PointColumns):
        return _encode_columns(points.columns())
    if type(points) is not list or not points or set(map(type, points)) != {dict}:
        return None
    count = len(points)
    if list(chain.from_iterable(points)) != _KEY_LIST * count:
        return None
    flat = list(chain.from_iterable(map(_ENTRY, points)))
    if list(map(type, flat)) != _TYPES * count:
        return None
    residuals = flat[3::7]
    if set(map(len, residuals)) != {3} or set(map(type, chain.from_iterable(residuals))) != {float}:
        return None
    try:
        ids = np.array((flat[0::7], flat[1::7], flat[2::7]), dtype="<i8")
    except OverflowError:
        return None
    floats = np.concatenate(
        (
            np.fromiter(chain.from_iterable(residuals), "<f8", 3 * count),
            np.array(flat[4::7], dtype="<f8"),
            np.array(flat[6::7], dtype="<f8"),
        )
    )
    if not np.isfinite(floats).all():
        return None
    return b"".join((FORMAT, ids.tobytes(), floats.tobytes(), bytes(flat[5::7])))


def _encode_columns(columns: Mapping[str, np.ndarray | None]) -> bytes | None:
    """`encode` of entries held as columns: int64 ids (none missing), an (n, 3) float64
    residual, float64 weights and standardised residuals, bool outlier flags; or None."""
    given = [columns.get(key) for key in KEYS]
    if any(column is None for column in given):
        return None
    found = cast(list[np.ndarray], given)
    index, session_id, point_id, residual, weight, outlier, standardised = found
    count = len(index)
    shapes = {key: (count, 3) if key == "residual_mm" else (count,) for key in KEYS}
    if not count or any(
        column.dtype != _DTYPES[key] or column.shape != shapes[key]
        for key, column in zip(KEYS, found, strict=True)
    ):
        return None
    numbers = np.concatenate((residual.reshape(-1), weight, standardised))
    if not np.isfinite(numbers).all():
        return None
    ids = np.array((index, session_id, point_id), dtype="<i8")
    return b"".join((FORMAT, ids.tobytes(), numbers.astype("<f8").tobytes(), outlier.tobytes()))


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
