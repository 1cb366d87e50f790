"""Forward kinematics: joint angles to probe-tip points and probe poses.

The batched path walks the chain from the probe back to the base, applying each joint's
transform to a point rather than multiplying 4x4 matrices: about 20 flops and one sin/cos pair
per joint and pose, on contiguous arrays processed in cache-sized chunks.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from aacmm_daemon.kinematics.joint_angles import JointAngles
from aacmm_daemon.kinematics.parameters import JOINTS, ParameterSet
from aacmm_daemon.kinematics.thermal import effective_lengths
from aacmm_daemon.kinematics.trigonometry import rotate, turned

_CHUNK = 4096


class ForwardModel:
    """A parameter set compiled into the constants the inner loops need."""

    __slots__ = ("_a", "_angles", "_ca", "_d", "_probe", "_sa", "_theta", "parameters")

    def __init__(self, parameters: ParameterSet) -> None:
        self.parameters = parameters
        alpha = [math.radians(v) for v in parameters.alpha_deg]
        a, d, probe = effective_lengths(parameters)  # thermal expansion: once, not per pose
        self._a = list(a)
        self._d = list(d)
        self._theta = [math.radians(v) for v in parameters.theta_deg]
        self._ca = [math.cos(v) for v in alpha]
        self._sa = [math.sin(v) for v in alpha]
        self._probe = tuple(probe)
        angles = JointAngles(parameters, self._a, self._d, self._ca, self._sa, self._probe)
        self._angles = angles if angles.active else None

    def point_deg(self, q_deg: Sequence[float]) -> tuple[float, float, float]:
        """One pose, in pure Python: cheaper than numpy's per-call overhead for a single frame."""
        cos, sin, rad = math.cos, math.sin, math.radians
        q = [rad(v) for v in q_deg]
        if self._angles is not None:
            q = self._angles.one(q)
        x, y, z = self._probe
        for i in range(JOINTS - 1, -1, -1):
            ca, sa = self._ca[i], self._sa[i]
            wx = x + self._a[i]
            wy = ca * y - sa * z
            z = sa * y + ca * z + self._d[i]
            phi = q[i] + self._theta[i]
            c, s = cos(phi), sin(phi)
            x = c * wx - s * wy
            y = s * wx + c * wy
        return x, y, z

    def points_rad(self, q_rad: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(N, 6) radians -> (N, 3) mm."""
        q = np.asarray(q_rad, dtype=float)
        if q.ndim != 2 or q.shape[1] != JOINTS:
            raise ValueError(f"joint angles must have shape (N, {JOINTS}), got {q.shape}")
        n = q.shape[0]
        result = np.empty((n, 3)) if out is None else out
        for start in range(0, n, _CHUNK):
            stop = min(start + _CHUNK, n)
            result[start:stop] = self._chunk(q[start:stop]).T
        return result

    @property
    def plain(self) -> bool:
        """No error-model angles (harmonics, deflection): the joints turn through q + theta."""
        return self._angles is None

    def points_trig(self, cos_q: np.ndarray, sin_q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """`points_rad` into `out` from cos q and sin q (6, N) of the poses (trigonometry.py),
        for a `plain` set: an angle sum instead of new sines."""
        n = cos_q.shape[1]
        width = min(n, _CHUNK)
        work = np.empty((3, JOINTS, width))
        for start in range(0, n, _CHUNK):
            poses = slice(start, min(start + _CHUNK, n))
            m = poses.stop - start
            cos, sin = turned(
                cos_q[:, poses], sin_q[:, poses], np.asarray(self._theta), tuple(work[:, :, :m])
            )
            out[poses] = self._chain(cos, sin).T
        return out

    def _chunk(self, q: np.ndarray) -> np.ndarray:
        if self._angles is None:
            # In rows (C order): q.T + theta would be laid out as q is, every row strided.
            phi = np.add(q.T, np.asarray(self._theta)[:, None], order="C")
            cos, sin = np.cos(phi), np.sin(phi)
        else:
            cos, sin = self._angles.cos_sin(q)
        return self._chain(cos, sin)

    def _chain(self, cos: np.ndarray, sin: np.ndarray) -> np.ndarray:
        """(3, M) points from the cos and sin (6, M) of the angles the joints turn through."""
        m = cos.shape[1]
        xyz = np.empty((3, m))
        x, y, z = xyz
        wx, wy, tmp = np.empty(m), np.empty(m), np.empty(m)
        last = JOINTS - 1
        # Joint 6 acts on the constant probe vector: fold it into scalars first.
        px, py, pz = self._probe
        ca, sa = self._ca[last], self._sa[last]
        kx, ky, kz = px + self._a[last], ca * py - sa * pz, sa * py + ca * pz + self._d[last]
        np.multiply(cos[last], kx, out=x)
        x -= sin[last] * ky
        np.multiply(sin[last], kx, out=y)
        y += cos[last] * ky
        z.fill(kz)
        for i in range(last - 1, -1, -1):
            ca, sa = self._ca[i], self._sa[i]
            np.add(x, self._a[i], out=wx)
            np.multiply(y, ca, out=wy)
            wy -= sa * z
            np.multiply(y, sa, out=tmp)
            z *= ca
            z += tmp
            z += self._d[i]
            rotate(cos[i], sin[i], wx, wy, (x, y, tmp))
        return xyz


def _as_poses(q_deg: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    q = np.asarray(q_deg, dtype=float)
    if q.ndim == 1:
        q = q[None, :]
    if q.ndim != 2 or q.shape[1] != JOINTS:
        raise ValueError(f"joint angles must have shape (N, {JOINTS}) in degrees, got {q.shape}")
    return q


def probe_points(
    parameters: ParameterSet, q_deg: np.ndarray | Sequence[Sequence[float]]
) -> np.ndarray:
    """(N, 6) joint angles in degrees -> (N, 3) probe-tip points in mm."""
    return ForwardModel(parameters).points_rad(np.radians(_as_poses(q_deg)))


def joint_transforms(parameters: ParameterSet, q_deg: np.ndarray) -> np.ndarray:
    """(N, 6, 4, 4): each joint's T_{i-1,i}, for callers that need frames (Jacobians, IK).

    With error-model blocks: at the set's temperatures and through the angles turned."""
    q = np.radians(_as_poses(q_deg))
    if parameters.terms.harmonics is not None or parameters.terms.compliance is not None:
        q = _turned_angles(parameters, q)
    a_mm, d_mm, _ = effective_lengths(parameters)
    n = q.shape[0]
    phi = q + np.radians(parameters.theta_deg)
    alpha = np.radians(parameters.alpha_deg)
    c, s = np.cos(phi), np.sin(phi)
    ca, sa = np.cos(alpha), np.sin(alpha)
    t = np.zeros((n, JOINTS, 4, 4))
    t[..., 0, 0], t[..., 0, 1], t[..., 0, 2] = c, -s * ca, s * sa
    t[..., 1, 0], t[..., 1, 1], t[..., 1, 2] = s, c * ca, -c * sa
    t[..., 2, 1], t[..., 2, 2] = sa, ca
    t[..., 0, 3] = np.asarray(a_mm) * c
    t[..., 1, 3] = np.asarray(a_mm) * s
    t[..., 2, 3] = d_mm
    t[..., 3, 3] = 1.0
    return t


def probe_poses(
    parameters: ParameterSet, q_deg: np.ndarray | Sequence[Sequence[float]]
) -> np.ndarray:
    """(N, 6) degrees -> (N, 4, 4): probe orientation (that of frame 6) and probe-tip position."""
    t = joint_transforms(parameters, np.asarray(q_deg, dtype=float))
    pose = t[:, 0]
    for i in range(1, JOINTS):
        pose = pose @ t[:, i]
    pose = pose.copy()
    pose[:, :3, 3] += pose[:, :3, :3] @ np.asarray(effective_lengths(parameters)[2])
    return pose


def _turned_angles(parameters: ParameterSet, q_rad: np.ndarray) -> np.ndarray:
    """(N, 6) radians the joints turn through, harmonics and gravity deflection included."""
    a, d, probe = effective_lengths(parameters)
    alpha = np.radians(parameters.alpha_deg)
    angles = JointAngles(parameters, a, d, np.cos(alpha), np.sin(alpha), probe)
    return angles.details(q_rad)[0]
