"""The report's per-point entries (`points`), held as columns until an entry is looked at.

A 2,000-point calibration has 2,000 entries; as dicts they cost 1 ms to build and the store
2 ms more to turn back into its columns (store/report_points.py), a third of everything a
calibration does around identify(). `PointResiduals` is a read-only sequence of exactly those
entries (same keys in the same order, same values and types), each made when it is indexed
or iterated; the store, which keeps the numbers as columns, reads `columns()` instead.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any, overload

import numpy as np

KEYS = ("index", "session_id", "point_id", "residual_mm", "weight", "outlier", "standardised")
"""An entry's keys, in the report's order."""


def _frozen(values: Any, dtype: type) -> np.ndarray:
    """A read-only array of `values`: a column of another PointResiduals as it is."""
    if isinstance(values, np.ndarray) and values.dtype == dtype and not values.flags.writeable:
        return values
    array = np.array(values, dtype=dtype)
    array.setflags(write=False)
    return array


class PointResiduals(Sequence[dict[str, Any]]):
    """Per point: its number in the report, session and point id (None until labelled), its
    residual (mm, x y z), robust weight, outlier flag and standardised residual."""

    __slots__ = ("_columns",)

    def __init__(
        self,
        index: Sequence[int] | np.ndarray,
        residual_mm: np.ndarray,
        weight: np.ndarray,
        outlier: np.ndarray,
        standardised: np.ndarray,
        session_id: Sequence[int] | np.ndarray | None = None,
        point_id: Sequence[int] | np.ndarray | None = None,
    ) -> None:
        count = len(index)
        columns = {
            "index": _frozen(index, np.int64),
            "session_id": None if session_id is None else _frozen(session_id, np.int64),
            "point_id": None if point_id is None else _frozen(point_id, np.int64),
            "residual_mm": _frozen(residual_mm, np.float64).reshape(count, 3),
            "weight": _frozen(weight, np.float64),
            "outlier": _frozen(outlier, np.bool_),
            "standardised": _frozen(standardised, np.float64),
        }
        if any(c is not None and len(c) != count for c in columns.values()):
            raise ValueError("every column of the point residuals needs one value per point")
        self._columns: dict[str, np.ndarray | None] = columns

    def columns(self) -> dict[str, np.ndarray | None]:
        """The columns by entry key (read-only arrays; the ids None while not labelled)."""
        return dict(self._columns)

    def labelled(
        self, session_ids: Sequence[int] | np.ndarray, point_ids: Sequence[int] | np.ndarray
    ) -> PointResiduals:
        """The same entries naming the session and point each came from."""
        ids = {"session_id": session_ids, "point_id": point_ids}
        return PointResiduals(**{**self._columns, **ids})  # type: ignore[arg-type]

    def subset(self, selection: np.ndarray) -> PointResiduals:
        """The entries a boolean mask or an index array selects (their `index` unchanged)."""
        picked = {k: None if v is None else v[selection] for k, v in self._columns.items()}
        return PointResiduals(**picked)  # type: ignore[arg-type]

    def flagged(self) -> PointResiduals:
        """The outliers' entries."""
        return self.subset(self._columns["outlier"])  # type: ignore[arg-type]

    def __len__(self) -> int:
        return len(self._columns["index"])  # type: ignore[arg-type]

    def __iter__(self) -> Iterator[dict[str, Any]]:
        count = len(self)
        lists = [[None] * count if v is None else v.tolist() for v in self._columns.values()]
        # A dict display per entry: twice as fast as dict(zip(KEYS, ...)).
        return iter(
            [
                {
                    "index": i,
                    "session_id": s,
                    "point_id": p,
                    "residual_mm": r,
                    "weight": w,
                    "outlier": o,
                    "standardised": t,
                }
                for i, s, p, r, w, o, t in zip(*lists, strict=True)
            ]
        )

    @overload
    def __getitem__(self, item: int) -> dict[str, Any]: ...

    @overload
    def __getitem__(self, item: slice) -> list[dict[str, Any]]: ...

    def __getitem__(self, item: int | slice) -> dict[str, Any] | list[dict[str, Any]]:
        if isinstance(item, slice):
            return list(self.subset(np.arange(len(self))[item]))
        k = range(len(self))[item]  # an IndexError as a list gives, negative indices too
        return {key: None if v is None else v[k].tolist() for key, v in self._columns.items()}

    def tolist(self) -> list[dict[str, Any]]:
        """The entries as a list of dicts (what JSON encoders ask an array-like for)."""
        return list(self)

    def __eq__(self, other: object) -> bool:
        """Equal to a list of the same entries, as the list would be (and to another such)."""
        if isinstance(other, (list, PointResiduals)):
            return len(self) == len(other) and list(self) == list(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"PointResiduals({list(self)!r})"
