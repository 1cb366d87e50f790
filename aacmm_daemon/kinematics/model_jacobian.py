"""The probe Jacobian of the whole error model: DH columns, then one column per block term.

Every added column is a DH column times something cheap (error_model.py names the terms):

    dP/dh{j}_{c1,s1,c2,s2} = dP/dtheta_j * (cos q_j, sin q_j, cos 2q_j, sin 2q_j)   per rad
    dP/dk{j}               = dP/dtheta_j * M_j(q) * 1e-6                           per µrad/N·m
    dP/dcte_link{j}        = 1e-6 dT_j (a_j dP/da_j + d_j dP/dd_j)                  per ppm/K
    dP/dcte_probe          = 1e-6 dT_probe R_06 probe                               per ppm/K

all evaluated at the angles turned (harmonics and deflection included) and the lengths at the
set's temperatures; the length columns are per mm at the reference temperature (times the
expansion factor). One approximation, stated: the gravity moment M_j depends on the geometry
too, and the DH columns leave out k_j dM_j/dparameter, a relative 1e-4 at 20 µrad/(N·m) and
10 N·m. It changes how fast the solver converges, never where: the residuals are computed
with the full model, and noise-free data are still fitted to rounding.
"""

from __future__ import annotations

import numpy as np

from aacmm_daemon.kinematics.error_model import JOINTS
from aacmm_daemon.kinematics.jacobian import (
    PARAMETER_COUNT,
    internal_vector,
    point_jacobian,
)
from aacmm_daemon.kinematics.joint_angles import JointAngles
from aacmm_daemon.kinematics.parameters import ParameterSet
from aacmm_daemon.kinematics.thermal import PPM, effective_lengths, length_factors

_A, _D, _THETA, _PROBE = 0, 6, 12, 24
_URAD = 1e-6


def model_jacobian(parameters: ParameterSet, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Probe points (3, N) mm and the Jacobian (K, 3, N) over `parameters.names`, internal units.

    For a plain DH set this is `point_jacobian`, unchanged in cost.
    """
    terms = parameters.terms
    if not terms.blocks:
        return point_jacobian(internal_vector(parameters), q_rad)
    a, d, probe = effective_lengths(parameters)
    alpha = np.radians(parameters.alpha_deg)
    ca, sa = np.cos(alpha), np.sin(alpha)
    angles = JointAngles(parameters, a, d, ca, sa, probe)
    turned, harmonic, moments = angles.details(np.asarray(q_rad, dtype=float))
    vector = np.concatenate(
        [a, d, np.radians(parameters.theta_deg), alpha, probe]  # the chain as it is now
    )
    points, rigid = point_jacobian(vector, turned)
    n = rigid.shape[2]
    jac = np.empty((len(parameters.names), 3, n))
    jac[:PARAMETER_COUNT] = rigid
    theta_columns = rigid[_THETA : _THETA + JOINTS]
    column = PARAMETER_COUNT
    if harmonic is not None:
        block = jac[column : column + 4 * JOINTS].reshape(JOINTS, 4, 3, n)
        np.multiply(theta_columns[:, None], harmonic.transpose(1, 0, 2)[:, :, None], out=block)
        column += 4 * JOINTS
    if moments is not None:
        np.multiply(theta_columns, _URAD * moments[:, None], out=jac[column : column + JOINTS])
        column += JOINTS
    thermal = terms.thermal
    if thermal is not None:
        excess = np.asarray(thermal.excess_k())
        for j in range(JOINTS):
            jac[column + j] = (PPM * excess[j]) * (
                parameters.a_mm[j] * rigid[_A + j] + parameters.d_mm[j] * rigid[_D + j]
            )
        tip = sum(parameters.probe_mm[k] * rigid[_PROBE + k] for k in range(3))
        jac[column + JOINTS] = PPM * excess[JOINTS] * tip
        factors = length_factors(thermal)
        jac[_A : _A + JOINTS] *= factors[:JOINTS, None, None]
        jac[_D : _D + JOINTS] *= factors[:JOINTS, None, None]
        jac[_PROBE : _PROBE + 3] *= factors[JOINTS]
    return points, jac
