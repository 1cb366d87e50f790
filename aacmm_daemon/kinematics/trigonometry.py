"""Cosines and sines of a pose set's joint angles, kept for the next call with the same poses.

A fit evaluates the same poses again and again (each linearisation, each forward pass of a
trial step), and their sines are a large part of each pass: with cos q and sin q kept, the
angles the chain turns through, q + theta, take an angle sum instead,

    cos(q + theta) = cos q cos theta - sin q sin theta
    sin(q + theta) = sin q cos theta + cos q sin theta

exact to rounding. One pose set is kept per thread, compared by value: a changed array is never
mistaken for the one kept.
"""

from __future__ import annotations

import threading

import numpy as np

_LOCAL = threading.local()


def joint_trigonometry(q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """cos q and sin q (6, N), in rows, of (N, 6) joint angles in radians (read-only)."""
    kept = getattr(_LOCAL, "angles", None)
    if kept is not None and kept[0].shape == q_rad.shape and np.array_equal(kept[0], q_rad):
        return kept[1], kept[2]
    rows = np.ascontiguousarray(q_rad.T)
    found = (np.array(q_rad, dtype=float), np.cos(rows), np.sin(rows))
    for array in found:
        array.setflags(write=False)
    _LOCAL.angles = found
    return found[1], found[2]


def rotate(
    c: np.ndarray | float,
    s: np.ndarray | float,
    u: np.ndarray,
    v: np.ndarray,
    out: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """(u, v) turned by the angle whose cos and sin are c and s, into `out` = (u', v',
    scratch), in place: u' = c u - s v, v' = s u + c v. Neither output may be u or v."""
    u_out, v_out, scratch = out
    np.multiply(c, u, out=u_out)
    np.multiply(s, v, out=scratch)
    u_out -= scratch
    np.multiply(s, u, out=v_out)
    np.multiply(c, v, out=scratch)
    v_out += scratch


def turned(
    cos_q: np.ndarray, sin_q: np.ndarray, theta_rad: np.ndarray, out: tuple[np.ndarray, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """cos and sin of q + theta (theta per joint) into `out` = (cos, sin, scratch), all (6, M)."""
    cos, sin, scratch = out
    cos_t, sin_t = np.cos(theta_rad)[:, None], np.sin(theta_rad)[:, None]
    rotate(cos_t, sin_t, cos_q, sin_q, (cos, sin, scratch))
    return cos, sin
