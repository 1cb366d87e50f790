"""Residual statistics in the form of the paper's tables (Tables 4-11, 13-17)."""

from __future__ import annotations

import numpy as np

STAT_KEYS = ("max_mm", "std_mm", "mean_abs_mm", "rms_mm")


def _column_statistics(columns: np.ndarray) -> list[dict[str, float]]:
    if columns.shape[0] == 0:
        raise ValueError("no residuals to summarise")
    magnitude = np.abs(columns)
    largest = columns[np.argmax(magnitude, axis=0), np.arange(columns.shape[1])]
    std = np.std(columns, axis=0, ddof=1) if columns.shape[0] > 1 else np.zeros(columns.shape[1])
    mean_abs = magnitude.mean(axis=0)
    rms = np.sqrt(np.mean(np.square(columns), axis=0))
    return [
        dict(zip(STAT_KEYS, map(float, values), strict=True))
        for values in zip(largest, std, mean_abs, rms, strict=True)
    ]


def axis_statistics(values: np.ndarray) -> dict[str, float]:
    """Signed value of largest magnitude, sample standard deviation, mean |.|, rms."""
    return _column_statistics(np.asarray(values, dtype=float).reshape(-1, 1))[0]


def residual_statistics(errors_mm: np.ndarray) -> dict[str, dict[str, float]]:
    """(N, 3) point errors (model minus reference) -> STATS of docs/interfaces.md.

    `distance` is the length of each point's error vector, so its max is never negative.
    """
    e = np.asarray(errors_mm, dtype=float)
    if e.ndim != 2 or e.shape[1] != 3:
        raise ValueError(f"errors must have shape (N, 3), got {e.shape}")
    columns = np.column_stack([e, np.linalg.norm(e, axis=1)])
    return dict(zip(("x", "y", "z", "distance"), _column_statistics(columns), strict=True))
