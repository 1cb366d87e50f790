"""Residual statistics in the form of the paper's tables (Tables 4-11, 13-17)."""

from __future__ import annotations

import threading

import numpy as np

STAT_KEYS = ("max_mm", "std_mm", "mean_abs_mm", "rms_mm")


def _row_statistics(rows: np.ndarray) -> list[dict[str, float]]:
    """Per row of a (k, N) array: the sums of np.mean and np.std (ddof=1), along contiguous
    rows and without their per-call checks (a report asks for a dozen series)."""
    count = rows.shape[1]
    if count == 0:
        raise ValueError("no residuals to summarise")
    magnitude = np.abs(rows)
    largest = rows[np.arange(rows.shape[0]), np.argmax(magnitude, axis=1)]
    if count > 1:
        centred = rows - (np.add.reduce(rows, axis=1) / count)[:, None]
        std = np.sqrt(np.add.reduce(centred * centred, axis=1) / (count - 1))
    else:
        std = np.zeros(rows.shape[0])
    mean_abs = np.add.reduce(magnitude, axis=1) / count
    rms = np.sqrt(np.add.reduce(rows * rows, axis=1) / count)
    return [
        dict(zip(STAT_KEYS, values, strict=True))
        for values in zip(*(v.tolist() for v in (largest, std, mean_abs, rms)), strict=True)
    ]


def axis_statistics(values: np.ndarray) -> dict[str, float]:
    """Signed value of largest magnitude, sample standard deviation, mean |.|, rms."""
    return _row_statistics(np.asarray(values, dtype=float).reshape(1, -1))[0]


def residual_statistics(errors_mm: np.ndarray) -> dict[str, dict[str, float]]:
    """(N, 3) point errors (model minus reference) -> STATS of docs/interfaces.md.

    `distance` is the length of each point's error vector, so its max is never negative.
    """
    return _statistics([errors_mm])[0]


def paired_statistics(
    before_mm: np.ndarray, after_mm: np.ndarray
) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, float]]]:
    """`residual_statistics` of the errors before and after a fit, in one pass.

    The figures of two read-only arrays (the errors a block keeps) are kept for the next call
    with the same two arrays: a report asks for them overall and again per kind, which for a
    calibration from reference points alone are the same arrays."""
    kept = getattr(_LOCAL, "pair", None)
    if kept is not None and kept[0] is before_mm and kept[1] is after_mm:
        return _copied(kept[2])
    found = _statistics([before_mm, after_mm])
    if not (_writeable(before_mm) or _writeable(after_mm)):
        _LOCAL.pair = (before_mm, after_mm, found)
    return _copied(found)


_LOCAL = threading.local()


def _writeable(values: np.ndarray) -> bool:
    return not isinstance(values, np.ndarray) or values.flags.writeable


def _copied(
    found: list[dict[str, dict[str, float]]],
) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, float]]]:
    before, after = ({axis: dict(figures) for axis, figures in s.items()} for s in found)
    return before, after


def _statistics(sets: list[np.ndarray]) -> list[dict[str, dict[str, float]]]:
    arrays = [np.asarray(e, dtype=float) for e in sets]
    for e in arrays:
        if e.ndim != 2 or e.shape[1] != 3 or e.shape[0] != arrays[0].shape[0]:
            raise ValueError(f"errors must have shape (N, 3), got {e.shape}")
    rows = np.empty((4 * len(arrays), arrays[0].shape[0]))
    for k, e in enumerate(arrays):
        x, y, z, distance = rows[4 * k : 4 * k + 4]
        x[:], y[:], z[:] = e.T
        np.sqrt(x * x + y * y + z * z, out=distance)  # np.linalg.norm's sum, in its order
    found = _row_statistics(rows)
    return [
        dict(zip(("x", "y", "z", "distance"), found[4 * k : 4 * k + 4], strict=True))
        for k in range(len(arrays))
    ]
