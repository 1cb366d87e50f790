"""The probe's direction in the base frame: the `ijk` of every point.

A probe's axis is given in frame 6 (the last joint's frame) as the direction of its stylus from
the arm towards the tip, the approach direction; the default is frame 6's z axis, along which
the nominal tip offset lies. A point's `ijk` is the opposite, rotated into the base frame: the
unit vector from the tip back along the shank towards the arm. That is I++ DME's convention
for IJK (it points out of the material), so the same vector serves the API and I++ clients.

Only the rotations of the chain act on a direction, so this walks the chain like the forward
model does for a point, without the translations: a few flops per joint and pose.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.parameters import JOINTS, ParameterSet
from aacmm_daemon.kinematics.trigonometry import rotate

DEFAULT_AXIS = (0.0, 0.0, 1.0)
AXIS_EXTRA = "probe_axis"
"""The parameter-set extra that carries the active probe's axis (frame 6, approach direction)."""


def unit_axis(axis: Sequence[float]) -> tuple[float, float, float]:
    """A finite, non-zero 3-vector scaled to length 1; ValueError otherwise."""
    values = [float(v) for v in axis]
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"a probe axis is 3 finite numbers, got {list(axis)!r}")
    norm = math.sqrt(sum(v * v for v in values))
    if norm < 1e-9:
        raise ValueError("a probe axis must not be the zero vector")
    x, y, z = (v / norm for v in values)
    return x, y, z


def probe_axis(parameters: ParameterSet) -> tuple[float, float, float]:
    """The axis a parameter set carries in its extras, else frame 6's z axis."""
    value: Any = parameters.extras.get(AXIS_EXTRA)
    return DEFAULT_AXIS if value is None else unit_axis(value)


class AxisModel:
    """A parameter set's joint rotations compiled for turning the probe axis into `ijk`."""

    __slots__ = ("_axis", "_ca", "_sa", "_theta")

    def __init__(self, parameters: ParameterSet) -> None:
        alpha = [math.radians(v) for v in parameters.alpha_deg]
        self._ca = [math.cos(v) for v in alpha]
        self._sa = [math.sin(v) for v in alpha]
        self._theta = [math.radians(v) for v in parameters.theta_deg]
        ax, ay, az = probe_axis(parameters)
        self._axis = (-ax, -ay, -az)

    def ijk_deg(self, q_deg: Sequence[float]) -> tuple[float, float, float]:
        """One pose, pure Python (the scalar path of triggers and tiny batches)."""
        x, y, z = self._axis
        cos, sin, rad = math.cos, math.sin, math.radians
        for i in range(JOINTS - 1, -1, -1):
            ca, sa = self._ca[i], self._sa[i]
            y, z = ca * y - sa * z, sa * y + ca * z
            phi = rad(q_deg[i]) + self._theta[i]
            c, s = cos(phi), sin(phi)
            x, y = c * x - s * y, s * x + c * y
        return x, y, z

    def ijk_rad(self, q_rad: np.ndarray) -> np.ndarray:
        """(N, 6) radians -> (N, 3) unit vectors; in place on three rows, like the forward
        model's point path."""
        q = np.asarray(q_rad, dtype=float)
        phi = q.T + np.asarray(self._theta)[:, None]
        cos, sin = np.cos(phi), np.sin(phi)
        n = q.shape[0]
        out = np.empty((3, n))
        x, y, z = out
        last = JOINTS - 1
        # The last joint acts on the constant axis: fold its alpha rotation into scalars.
        ax, ay, az = self._axis
        ca, sa = self._ca[last], self._sa[last]
        ky, kz = ca * ay - sa * az, sa * ay + ca * az
        np.multiply(cos[last], ax, out=x)
        x -= sin[last] * ky
        np.multiply(sin[last], ax, out=y)
        y += cos[last] * ky
        z.fill(kz)
        wx, wy, tmp = np.empty(n), np.empty(n), np.empty(n)
        for i in range(last - 1, -1, -1):
            ca, sa = self._ca[i], self._sa[i]
            wx[:] = x
            np.multiply(y, ca, out=wy)
            np.multiply(z, sa, out=tmp)
            wy -= tmp
            np.multiply(y, sa, out=tmp)
            z *= ca
            z += tmp
            rotate(cos[i], sin[i], wx, wy, (x, y, tmp))
        return out.T
