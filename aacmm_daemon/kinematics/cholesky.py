"""Cholesky factorisation and solves of the small normal matrices, straight from LAPACK.

The solver and the report factor matrices of some 25 rows a few times per calibration;
scipy.linalg's cho_factor and cho_solve spend several times the factorisation itself on
checking and converting their arguments. These call the same LAPACK routines (potrf, potrs)
with the same arguments, so the results are the same to the last bit.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import dpotrf, dpotrs


class NotPositiveDefinite(ArithmeticError):
    """The matrix has no Cholesky factor (a pivot is not positive)."""


def cholesky(matrix: np.ndarray, *, lower: bool = False) -> np.ndarray:
    """The Cholesky factor of a symmetric positive-definite float matrix (the other triangle
    of the result is not cleared), or NotPositiveDefinite."""
    factor, info = dpotrf(matrix, lower=lower, clean=False)
    if info > 0:
        raise NotPositiveDefinite(f"leading minor {info} is not positive definite")
    if info < 0:
        raise ValueError(f"potrf: argument {-info} is invalid")
    return factor


def cholesky_solve(factor: np.ndarray, rhs: np.ndarray, *, lower: bool = False) -> np.ndarray:
    """x with A x = rhs, from the `cholesky` factor of A (rhs a vector or a matrix)."""
    if not len(rhs):  # nothing to solve for (potrs refuses empty arguments)
        return np.array(rhs, dtype=float)
    solution, info = dpotrs(factor, rhs, lower=lower)
    if info != 0:
        raise ValueError(f"potrs: argument {-info} is invalid")
    return solution
