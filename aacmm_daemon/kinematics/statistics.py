"""Residual statistics in the form of the paper's tables (Tables 4-11, 13-17)."""

from __future__ import annotations

import numpy as np

STAT_KEYS = ("max_mm", "std_mm", "mean_abs_mm", "rms_mm")


def _column_statistics(columns: np.ndarray) -> list[dict[str, float]]:
    """Per column; the sums are np.mean's and np.std's own (same values), without their
    per-call checks (a report asks for a dozen columns)."""
    count = columns.shape[0]
    if count == 0:
        raise ValueError("no residuals to summarise")
    magnitude = np.abs(columns)
    largest = columns[np.argmax(magnitude, axis=0), np.arange(columns.shape[1])]
    if count > 1:
        centred = columns - np.add.reduce(columns, axis=0) / count
        std = np.sqrt(np.add.reduce(centred * centred, axis=0) / (count - 1))
    else:
        std = np.zeros(columns.shape[1])
    mean_abs = np.add.reduce(magnitude, axis=0) / count
    rms = np.sqrt(np.add.reduce(columns * columns, axis=0) / count)
    return [
        dict(zip(STAT_KEYS, values, strict=True))
        for values in zip(*(v.tolist() for v in (largest, std, mean_abs, rms)), strict=True)
    ]


def axis_statistics(values: np.ndarray) -> dict[str, float]:
    """Signed value of largest magnitude, sample standard deviation, mean |.|, rms."""
    return _column_statistics(np.asarray(values, dtype=float).reshape(-1, 1))[0]


def residual_statistics(errors_mm: np.ndarray) -> dict[str, dict[str, float]]:
    """(N, 3) point errors (model minus reference) -> STATS of docs/interfaces.md.

    `distance` is the length of each point's error vector, so its max is never negative.
    """
    return _statistics([errors_mm])[0]


def paired_statistics(
    before_mm: np.ndarray, after_mm: np.ndarray
) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, float]]]:
    """`residual_statistics` of the errors before and after a fit, in one pass."""
    before, after = _statistics([before_mm, after_mm])
    return before, after


def _statistics(sets: list[np.ndarray]) -> list[dict[str, dict[str, float]]]:
    arrays = [np.asarray(e, dtype=float) for e in sets]
    for e in arrays:
        if e.ndim != 2 or e.shape[1] != 3 or e.shape[0] != arrays[0].shape[0]:
            raise ValueError(f"errors must have shape (N, 3), got {e.shape}")
    columns = np.empty((arrays[0].shape[0], 4 * len(arrays)))
    for k, e in enumerate(arrays):
        columns[:, 4 * k : 4 * k + 3] = e
        columns[:, 4 * k + 3] = np.sqrt(np.add.reduce(e * e, axis=1))  # np.linalg.norm's sum
    found = _column_statistics(columns)
    return [
        dict(zip(("x", "y", "z", "distance"), found[4 * k : 4 * k + 4], strict=True))
        for k in range(len(arrays))
    ]
