"""Encoder harmonics: the periodic error of each encoder, as a correction of its reading.

The true joint angle is q + c1 cos q + s1 sin q + c2 cos 2q + s2 sin 2q, q the encoder angle
(error_model.py). The corrections are small (arc-seconds), so the chain's cos/sin of the
corrected angle are obtained from those of the uncorrected one by a small rotation whose
cos/sin are short polynomials: exact to rounding for |correction| below SMALL_RAD, and no
transcendental function per pose beyond the one sin/cos pair every joint already needs.
"""

from __future__ import annotations

import math

import numpy as np

from aacmm_daemon.kinematics.error_model import Harmonics

SMALL_RAD = 0.01
"""Below this the polynomials of `small_turn` are exact to 1e-17 (terms up to the 5th power)."""
TINY_RAD = 1e-3
"""Below this (206 arc-seconds) two terms are exact to 5e-14."""


def coefficients_rad(harmonics: Harmonics | None) -> np.ndarray | None:
    """(6, 4) radians, or None when the block is absent or all zero."""
    if harmonics is None:
        return None
    table = np.radians(np.asarray(harmonics.coefficients_deg, dtype=float))
    return table if np.any(table) else None


def basis(cos_q: np.ndarray, sin_q: np.ndarray) -> np.ndarray:
    """(4, ...) cos q, sin q, cos 2q, sin 2q from cos q and sin q."""
    return np.stack([cos_q, sin_q, cos_q * cos_q - sin_q * sin_q, 2.0 * sin_q * cos_q])


def correction(coefficients: np.ndarray, cos_q: np.ndarray, sin_q: np.ndarray) -> np.ndarray:
    """(6, m) radians from (6, 4) coefficients and (6, m) cos/sin of the encoder angles."""
    c = coefficients[:, :, None]
    both = sin_q * cos_q
    delta = c[:, 0] * cos_q
    delta += c[:, 1] * sin_q
    delta += (2.0 * c[:, 3]) * both
    square = cos_q * cos_q
    square -= sin_q * sin_q
    square *= c[:, 2]
    delta += square
    return delta


def small_turn(cos: np.ndarray, sin: np.ndarray, delta: np.ndarray) -> tuple[np.ndarray, ...]:
    """cos and sin of (phi + delta) from those of phi, for |delta| < SMALL_RAD.

    Below TINY_RAD two terms of each series suffice (error delta^4 / 24 < 5e-14); above, five.
    """
    d2 = delta * delta
    if float(d2.max(initial=0.0)) < TINY_RAD * TINY_RAD:
        cd = 1.0 - 0.5 * d2
        d2 *= -1.0 / 6.0
        d2 += 1.0
        d2 *= delta
        sd = d2
    else:
        cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 / 720.0))
        sd = delta * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 / 5040.0)))
    new_cos = cos * cd
    new_cos -= sin * sd
    sin *= cd
    sin += cos * sd
    return new_cos, sin


def largest_rad(coefficients: np.ndarray | None) -> float:
    """A bound on the correction over every angle."""
    return 0.0 if coefficients is None else float(np.abs(coefficients).sum(axis=1).max())


def correction_one(rows: list[list[float]], q_rad: list[float]) -> list[float]:
    """The corrected angles of one pose, in pure Python (the scalar path); rows: (6, 4) rad."""
    out = []
    for row, q in zip(rows, q_rad, strict=True):
        c, s = math.cos(q), math.sin(q)
        out.append(q + row[0] * c + row[1] * s + row[2] * (c * c - s * s) + row[3] * 2 * s * c)
    return out
