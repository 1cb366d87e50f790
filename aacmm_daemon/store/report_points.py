"""A calibration report's per-point entries stored as columns of numbers, not as JSON text.

A 2,000-point report is 390 kB of JSON, 94 % of it the `points` list, whose key names repeat
in every entry; the commit that makes it durable writes (and fsyncs) every byte, and a read
parses every byte again. As columns (int64 ids, float64 residuals and figures, one byte per
outlier flag) the points take 130 kB and are written and read with one numpy call per column;
format 2 holds an id column that is an arithmetic series (the index, a session's point ids, the
session id) as its start and step, and equal weights as one value: 66 kB, and the commit of a
2,000-point calibration fsyncs half as many pages (1.15 ms became 0.45-0.5).
Only entries of exactly the shape a calibration writes are stored so, and only with finite
numbers; anything else stays in the JSON, which refuses NaN and Infinity as before. Entries
may come as dicts or already as columns (`PointColumns`: what the calibration service hands
over), which are written as they are.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from itertools import chain
from operator import itemgetter
from typing import Any, Protocol, cast, runtime_checkable

import numpy as np

from aacmm_daemon.store.errors import StoreError

KEYS = ("index", "session_id", "point_id", "residual_mm", "weight", "outlier", "standardised")
"""An entry's keys, in the report's order (the order a read gives back)."""

FORMAT = b"\x02"
"""First byte of the column format, so another layout can be told apart (1: every column raw)."""
_FIRST = b"\x01"
_RAW, _SERIES, _CONSTANT = b"r", b"s", b"c"
"""How a column is held: its values; start and step of an arithmetic series (the index, a
session's point ids); one value (the session id, the weights of a fit with no outlier)."""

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
    residual = np.fromiter(chain.from_iterable(residuals), "<f8", 3 * count)
    weight, standardised = (np.array(flat[k::7], dtype="<f8") for k in (4, 6))
    outlier = np.array(flat[5::7], dtype="?")
    return _pack(ids, residual, weight, outlier, standardised)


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
    ids = np.array((index, session_id, point_id), dtype="<i8")
    return _pack(ids, residual.reshape(-1), weight, outlier, standardised)


def _pack(
    ids: np.ndarray,
    residual: np.ndarray,
    weight: np.ndarray,
    outlier: np.ndarray,
    standardised: np.ndarray,
) -> bytes | None:
    """Format 2: the count, the three id columns and the weights each raw or as a series or a
    constant (which halves what the commit writes and fsyncs), then the residuals, the
    standardised residuals and one byte per outlier flag; None if a number is not finite."""
    if not all(np.isfinite(numbers).all() for numbers in (residual, weight, standardised)):
        return None
    parts = [FORMAT, struct.pack("<I", len(weight))]
    parts += [_integers(column) for column in ids]
    parts += [_floats(weight.astype("<f8")), residual.astype("<f8").tobytes()]
    parts += [standardised.astype("<f8").tobytes(), outlier.astype("?").tobytes()]
    return b"".join(parts)


def _integers(column: np.ndarray) -> bytes:
    """An int64 column as a series when it is one (int64 steps wrap as the column does)."""
    steps = np.diff(column)
    step = steps[0] if len(steps) else np.int64(0)
    if np.all(steps == step):
        return _SERIES + np.array((column[0], step), dtype="<i8").tobytes()
    return _RAW + column.astype("<i8").tobytes()


def _floats(column: np.ndarray) -> bytes:
    """A float64 column as one value when every value has the same bits (-0.0 is not 0.0)."""
    bits = column.view("<i8")
    if np.all(bits == bits[0]):
        return _CONSTANT + column[:1].tobytes()
    return _RAW + column.tobytes()


class _Reader:
    """Reads format 2 front to back; any shortfall or excess is a damaged row."""

    def __init__(self, packed: bytes, count: int) -> None:
        self.packed, self.count, self.at = packed, count, len(FORMAT) + 4

    def take(self, dtype: str, count: int) -> np.ndarray:
        size = np.dtype(dtype).itemsize * count
        if self.at + size > len(self.packed):
            raise _damaged()
        found = np.frombuffer(self.packed, dtype, count, self.at)
        self.at += size
        return found

    def column(self, dtype: str) -> np.ndarray:
        kind = self.packed[self.at : self.at + 1]
        self.at += 1
        if kind == _RAW:
            return self.take(dtype, self.count)
        if kind == _SERIES and dtype == "<i8":
            start, step = self.take(dtype, 2)
            return start + step * np.arange(self.count, dtype="<i8")
        if kind == _CONSTANT and dtype == "<f8":
            return np.repeat(self.take(dtype, 1), self.count)
        raise _damaged()


def _damaged() -> StoreError:
    return StoreError("stored report points are not in a format this program knows: damaged")


def _columns_of(packed: bytes) -> tuple[list[list[int]], np.ndarray, np.ndarray, np.ndarray, bytes]:
    """The ids, weights, residuals, standardised residuals and outlier bytes of either format."""
    if packed[:1] == _FIRST:
        count, rest = divmod(len(packed) - 1, _ROW_BYTES)
        if rest:
            raise _damaged()
        ids = np.frombuffer(packed, "<i8", 3 * count, 1).reshape(3, count).tolist()
        floats = np.frombuffer(packed, "<f8", 5 * count, 1 + 24 * count)
        residuals, weights = floats[: 3 * count], floats[3 * count : 4 * count]
        return ids, weights, residuals, floats[4 * count :], packed[1 + 64 * count :]
    if packed[:1] != FORMAT or len(packed) < len(FORMAT) + 4:
        raise _damaged()
    (count,) = struct.unpack_from("<I", packed, len(FORMAT))
    reader = _Reader(packed, count)
    ids = [reader.column("<i8").tolist() for _ in range(3)]
    weights = reader.column("<f8")
    residuals, standardised = reader.take("<f8", 3 * count), reader.take("<f8", count)
    outliers = packed[reader.at :]
    if len(outliers) != count:
        raise _damaged()
    return ids, weights, residuals, standardised, outliers


def decode(packed: bytes) -> list[dict[str, Any]]:
    """The entries `encode` stored, equal to the ones it was given (key order included)."""
    ids, weight_column, residual_column, standardised_column, flags = _columns_of(packed)
    count = len(flags)
    residuals = residual_column.reshape(count, 3).tolist()
    weights, standardised = weight_column.tolist(), standardised_column.tolist()
    outliers = [flag == 1 for flag in flags]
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
