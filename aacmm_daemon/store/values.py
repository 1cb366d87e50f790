"""Checks and conversions for values entering the store.

They run in the caller's thread before anything is queued, so a bad value is reported with
the field's name and never reaches SQLite (which would store a string in a REAL column, or
overflow on a 65-bit integer, without a useful message).
"""

from __future__ import annotations

import json
import math
import operator
import struct
from collections.abc import Mapping, Sequence
from typing import Any

import pydantic_core

from aacmm_daemon.store.errors import InvalidRecordError

_INT64 = (-(2**63), 2**63 - 1)


def integer(name: str, value: Any) -> int:
    """An exact integer (numpy integers welcome, floats and bools refused)."""
    if isinstance(value, bool) or not hasattr(value, "__index__"):
        raise InvalidRecordError(f"{name} must be an integer, got {value!r}")
    result = operator.index(value)
    if not _INT64[0] <= result <= _INT64[1]:
        raise InvalidRecordError(f"{name} = {result} does not fit in a 64-bit integer")
    return result


def optional_integer(name: str, value: Any) -> int | None:
    return None if value is None else integer(name, value)


def real(name: str, value: Any) -> float:
    """A finite float; NaN and infinity are refused because JSON clients cannot read them."""
    if isinstance(value, (str, bytes, bool)) or not hasattr(value, "__float__"):
        raise InvalidRecordError(f"{name} must be a number, got {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise InvalidRecordError(f"{name} must be finite, got {result}")
    return result


def _items(name: str, value: Any, length: int | None, what: str) -> Sequence[Any]:
    if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
        raise InvalidRecordError(f"{name} must be a list of {what}, got {value!r}")
    if length is not None and len(value) != length:
        raise InvalidRecordError(f"{name} must have {length} values, got {len(value)}")
    return value


def vector(name: str, value: Any, length: int) -> tuple[float, ...]:
    items = _items(name, value, length, "numbers")
    return tuple(real(f"{name}[{i}]", item) for i, item in enumerate(items))


def float64le(numbers: Sequence[float]) -> bytes:
    """Checked numbers as little-endian float64, the store's binary column format: a query
    reads a whole session's worth with one `numpy.frombuffer`, not a JSON parse per point."""
    return struct.pack(f"<{len(numbers)}d", *numbers)


NO_REFERENCE = (math.nan,) * 3
"""The reference of a point without one, in the binary column (JSON has null)."""


def calibration_f64(q_deg: Sequence[float], reference_mm: Sequence[float] | None) -> bytes:
    """A point's binary column: its 6 joint angles, then its reference (NaN: none)."""
    return float64le((*q_deg, *(NO_REFERENCE if reference_mm is None else reference_mm)))


def integers(name: str, value: Any, length: int | None = None) -> tuple[int, ...]:
    items = _items(name, value, length, "integers")
    return tuple(integer(f"{name}[{i}]", item) for i, item in enumerate(items))


def text(name: str, value: Any, *, empty: bool = False) -> str:
    if not isinstance(value, str):
        raise InvalidRecordError(f"{name} must be text, got {value!r}")
    if not empty and not value.strip():
        raise InvalidRecordError(f"{name} must not be empty")
    return value


def optional_text(name: str, value: Any) -> str | None:
    return None if value is None else text(name, value, empty=True)


def mapping(name: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise InvalidRecordError(
            f"{name} must be a JSON object (a dict), got {type(value).__name__}"
        )
    return dict(value)


def _array_to_list(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"a {type(value).__name__} cannot be stored as JSON")


def dump_json(name: str, value: Any, *, report: bool = False) -> str:
    """Strict JSON text; arrays (anything with `tolist`) become lists.

    A `report` (a document this package built: JSON types, numpy values) goes through
    pydantic's Rust encoder, which writes the same round-trip floats as `json` five times
    faster (a 2,000-point calibration report: 3 ms, not 15) but would also write sets, bytes
    or non-string keys that `json` refuses; anything in it that is not strict JSON (NaN,
    Infinity) or that it cannot write goes through `json`, for its exact error.
    """
    return dump_report(name, value)[0].decode() if report else _strict(name, value)


def dump_report(name: str, value: Any) -> tuple[bytes, bool]:
    """A report's JSON as UTF-8 (as `dump_json` writes it, without making a str of 400 kB
    that SQLite would encode again), and whether it was written without converting anything
    (no array, no detour through `json`): then `value` itself is what reads back."""
    converted = False

    def fallback(item: Any) -> Any:
        nonlocal converted
        converted = True
        return _array_to_list(item)

    try:
        text = pydantic_core.to_json(value, fallback=fallback)
        if not _nonfinite(text):
            return text, not converted
    except pydantic_core.PydanticSerializationError:
        pass
    return _strict(name, value).encode(), False


def _nonfinite(text: bytes) -> bool:
    """Whether pydantic wrote a NaN or an Infinity. Found from their first letters, which
    reports hardly contain (one memchr each, not a substring search of 400 kB: 0.5 ms)."""
    for token in (b"NaN", b"Infinity"):
        at = text.find(token[:1])
        while at >= 0:
            if text.startswith(token, at):
                return True
            at = text.find(token[:1], at + 1)
    return False


def _strict(name: str, value: Any) -> str:
    try:
        return json.dumps(value, allow_nan=False, default=_array_to_list, separators=(",", ":"))
    except (TypeError, ValueError) as exc:
        raise InvalidRecordError(f"{name} cannot be stored as JSON: {exc}") from exc


def load_json(value: str | bytes | None) -> Any:
    """The stored document (pydantic's parser: three times faster than `json` on reports)."""
    return None if value is None else pydantic_core.from_json(value)


def limit(value: int | None) -> int:
    """A page's row limit for SQL (None: no limit, which SQLite spells -1)."""
    if value is None:
        return -1
    checked = integer("limit", value)
    if checked < 0:
        raise InvalidRecordError(f"limit must not be negative, got {checked}")
    return checked


def page(after: int, limit_rows: int | None) -> tuple[int, int]:
    """SQL arguments of a page: ids above `after`, at most `limit_rows` rows (-1: no limit)."""
    return integer("after", after), limit(limit_rows)
