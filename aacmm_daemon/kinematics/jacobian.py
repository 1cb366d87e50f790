"""Analytic Jacobian of the probe-tip point with respect to the 27 geometric parameters.

Each parameter of eq. (1) moves the probe in a way that has a closed form in the joint frames:
with `z_{i-1}`, `o_{i-1}` the axis and origin of joint i and `x_i`, `o_i` the x axis and origin
of frame i (all in the base frame) and `P` the probe tip,

    dP/dd_i     = z_{i-1}                  dP/dtheta_i = z_{i-1} x (P - o_{i-1})
    dP/da_i     = x_i                      dP/dalpha_i = x_i x (P - o_i)
    dP/dprobe   = R_06 (its three columns)

so one forward pass over the frames gives all 27 columns, with no finite differences. Inside, the
columns of angles are per RADIAN; `probe_jacobian` converts them to per DEGREE for callers.

Layout: the internal array is (27, 3, N), parameter-major, so that `J.reshape(27, 3 * N).T` is the
(3N, 27) identification matrix in column-major order (what LAPACK wants) without a copy; its
rows are component-major: all x residuals, then all y, then all z.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Sequence

import numpy as np

from aacmm_daemon.kinematics.forward import _as_poses
from aacmm_daemon.kinematics.parameters import JOINTS, PARAMETER_NAMES, ParameterSet, is_angle
from aacmm_daemon.kinematics.trigonometry import joint_trigonometry, turned

PARAMETER_COUNT = len(PARAMETER_NAMES)
_A, _D, _THETA, _ALPHA, _PROBE = 0, 6, 12, 18, 24
ANGLE_MASK = np.array([is_angle(n) for n in PARAMETER_NAMES])
"""True where a parameter is an angle (degrees outside, radians inside)."""
_TO_INTERNAL = np.where(ANGLE_MASK, math.pi / 180.0, 1.0)
INDEX = {name: i for i, name in enumerate(PARAMETER_NAMES)}


def to_internal(names: Sequence[str]) -> np.ndarray:
    """Factor from external to internal units per name: pi/180 for angles, else 1."""
    return np.array([math.pi / 180.0 if is_angle(n) else 1.0 for n in names])


def column_index(parameters: ParameterSet) -> dict[str, int]:
    """Name -> column of this set's Jacobian and internal vector (27 DH, then block terms)."""
    return {name: i for i, name in enumerate(parameters.names)}


def internal_vector(parameters: ParameterSet) -> np.ndarray:
    """The parameters in `parameters.names` order (PARAMETER_NAMES, then the blocks' terms),
    lengths in mm and angles in radians."""
    p = parameters
    dh = np.array(p.a_mm + p.d_mm + p.theta_deg + p.alpha_deg + p.probe_mm) * _TO_INTERNAL
    extra = p.terms.names
    if not extra:
        return dh
    return np.concatenate([dh, p.values(extra) * to_internal(extra)])


def external_vector(parameters: ParameterSet) -> np.ndarray:
    """The parameters in `parameters.names` order in their external units (mm, degrees): the
    values of `ParameterSet.values` without a look-up per name."""
    p = parameters
    dh = np.array(p.a_mm + p.d_mm + p.theta_deg + p.alpha_deg + p.probe_mm)
    extra = p.terms.names
    return np.concatenate([dh, p.values(extra)]) if extra else dh


def from_internal(base: ParameterSet, vector: np.ndarray) -> ParameterSet:
    """A parameter set from a vector in internal units, keeping `base`'s extras and blocks."""
    full = np.asarray(vector, dtype=float)
    external = (full[:PARAMETER_COUNT] / _TO_INTERNAL).tolist()
    extra = base.terms.names
    terms = base.terms
    if extra:
        values = full[PARAMETER_COUNT:] / to_internal(extra)
        terms = terms.with_values(dict(zip(extra, values.tolist(), strict=True)))
    return ParameterSet(
        a_mm=tuple(external[_A:_D]),
        d_mm=tuple(external[_D:_THETA]),
        theta_deg=tuple(external[_THETA:_ALPHA]),
        alpha_deg=tuple(external[_ALPHA:_PROBE]),
        probe_mm=tuple(external[_PROBE:]),
        extras=base.extras,
        terms=terms,
    )


_CHUNK = 4096
"""Poses per pass: bounds the scratch (about 0.5 kB a pose) of a large pose set."""


def _cross_into(out: np.ndarray, u: np.ndarray, v: np.ndarray, tmp: np.ndarray) -> None:
    """out[k, :, n] = u[k, :, n] x v[k, :, n] for stacks of 3-vectors laid out (K, 3, N);
    `tmp` is (K, N) scratch."""
    for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        np.multiply(u[:, b], v[:, c], out=out[:, a])
        np.multiply(u[:, c], v[:, b], out=tmp)
        out[:, a] -= tmp


def point_jacobian(vector: np.ndarray, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Probe points (3, N) mm and their Jacobian (27, 3, N): mm per mm and mm per RADIAN.

    `vector` is the 27-vector of `internal_vector`; `q_rad` is (N, 6) in radians. Every
    operation writes into the result or into scratch this thread keeps (at most 2 MB): fresh
    temporaries of the pose count's size, each page-faulted in anew, cost more than the
    arithmetic. The poses' cos q and sin q are kept for the next call (trigonometry.py).
    """
    p = np.asarray(vector, dtype=float)
    q = np.asarray(q_rad, dtype=float)
    n = q.shape[0]
    jac = np.empty((PARAMETER_COUNT, 3, n))
    point = np.empty((3, n))
    scratch = _scratch(min(n, _CHUNK))
    cos_q, sin_q = joint_trigonometry(q)
    for start in range(0, n, _CHUNK):
        poses = slice(start, min(start + _CHUNK, n))
        scratch.fill(p, cos_q[:, poses], sin_q[:, poses], jac[:, :, poses], point[:, poses])
    return point, jac


_LOCAL = threading.local()


def _scratch(width: int) -> _Scratch:
    """This thread's scratch, grown to `width` poses when it is narrower."""
    found: _Scratch | None = getattr(_LOCAL, "scratch", None)
    if found is None or found.width < width:
        found = _LOCAL.scratch = _Scratch(width)
    return found


class _Scratch:
    """The work arrays of one chunk: frame axes, origins, differences and products."""

    def __init__(self, width: int) -> None:
        self.width = width
        self.origins = np.zeros((JOINTS + 1, 3, width))  # o_0 = 0 (never written), o_1 .. o_6
        self.y, self.z, self.u, self.tmp = np.empty((4, 3, width))
        self.diff = np.empty((JOINTS, 3, width))
        self.products = np.empty((JOINTS, width))
        self.phi, self.cos, self.sin = np.empty((3, JOINTS, width))  # phi: (6, N) scratch

    def fill(
        self,
        p: np.ndarray,
        cos_q: np.ndarray,
        sin_q: np.ndarray,
        jac: np.ndarray,
        point: np.ndarray,
    ) -> None:
        """Points and Jacobian columns of poses given by cos q, sin q (6, at most the width)."""
        m = cos_q.shape[1]
        cos, sin = turned(
            cos_q, sin_q, p[_THETA:_ALPHA], (self.cos[:, :m], self.sin[:, :m], self.phi[:, :m])
        )
        ca, sa = np.cos(p[_ALPHA:_PROBE]), np.sin(p[_ALPHA:_PROBE])
        origins, diff = self.origins[:, :, :m], self.diff[:, :, :m]
        y, z, u, tmp = self.y[:, :m], self.z[:, :m], self.u[:, :m], self.tmp[:, :m]
        axes = jac[_D:_THETA]  # z_{i-1}: the d_i columns are the joint axes themselves
        xs = jac[_A:_D]  # x_i: the a_i columns
        x = jac[_PROBE]  # the base frame's x axis to start with; overwritten at the end
        x[...] = 0.0
        y[...] = 0.0
        z[...] = 0.0
        x[0], y[1], z[2] = 1.0, 1.0, 1.0
        for i in range(JOINTS):
            c, s = cos[i], sin[i]
            axes[i] = z
            x_new = xs[i]
            np.multiply(x, c, out=x_new)
            np.multiply(y, s, out=tmp)
            x_new += tmp
            np.multiply(y, c, out=u)
            np.multiply(x, s, out=tmp)
            u -= tmp
            np.multiply(u, ca[i], out=y)
            np.multiply(z, sa[i], out=tmp)
            y += tmp
            z *= ca[i]
            np.multiply(u, sa[i], out=tmp)
            z -= tmp
            x = x_new
            origin = origins[i + 1]
            np.multiply(axes[i], p[_D + i], out=origin)
            origin += origins[i]
            np.multiply(x_new, p[_A + i], out=tmp)
            origin += tmp
        jac[_PROBE], jac[_PROBE + 1], jac[_PROBE + 2] = x, y, z
        np.multiply(x, p[_PROBE], out=point)
        point += origins[JOINTS]
        for k, axis in ((1, y), (2, z)):
            np.multiply(axis, p[_PROBE + k], out=tmp)
            point += tmp
        products = self.products[:, :m]
        np.subtract(point, origins[:JOINTS], out=diff)
        _cross_into(jac[_THETA:_ALPHA], axes, diff, products)
        np.subtract(point, origins[1:], out=diff)
        _cross_into(jac[_ALPHA:_PROBE], xs, diff, products)


def probe_jacobian(
    parameters: ParameterSet,
    q_deg: np.ndarray | Sequence[Sequence[float]],
    names: Sequence[str] = PARAMETER_NAMES,
) -> np.ndarray:
    """(N, 6) degrees -> (N, 3, len(names)): dP/dparameter in mm per mm and mm per DEGREE.

    Names may be any of `parameters.names` (block terms per their external unit)."""
    from aacmm_daemon.kinematics.model_jacobian import model_jacobian

    index = column_index(parameters)
    unknown = [n for n in names if n not in index]
    if unknown:
        raise ValueError(f"unknown parameter names: {', '.join(unknown)}")
    q = np.radians(_as_poses(q_deg))
    _, jac = model_jacobian(parameters, q)
    columns = [index[n] for n in names]
    return np.ascontiguousarray(jac[columns].transpose(2, 1, 0) * to_internal(names))
