"""Thermal expansion of the arm's lengths: a scaling of the parameter set, once per temperature.

The lengths of a parameter set are those at the thermal block's reference temperature; link j's
a_j and d_j, and the probe offset, grow by cte 1e-6 (T - T_ref) at temperature T (see
error_model.py). Nothing here is per pose: the compensation rebuilds its forward model when a
temperature arrives, never per frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from aacmm_daemon.kinematics.error_model import JOINTS, Thermal
from aacmm_daemon.kinematics.parameters import ParameterSet

PPM = 1e-6


def length_factors(thermal: Thermal | None) -> np.ndarray:
    """(7,): the factor on link 1..6's lengths and on the probe offset at the block's state."""
    if thermal is None:
        return np.ones(JOINTS + 1)
    excess = np.asarray(thermal.excess_k())
    return 1.0 + PPM * np.asarray(thermal.cte_ppm_per_k) * excess


def effective_lengths(
    parameters: ParameterSet,
) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, float, float]]:
    """a, d (6 each) and the probe offset (3), mm, at the set's temperatures."""
    thermal = parameters.terms.thermal
    if thermal is None or thermal.temperatures_c is None:
        return parameters.a_mm, parameters.d_mm, parameters.probe_mm
    f = length_factors(thermal)
    a = tuple(float(v) for v in np.asarray(parameters.a_mm) * f[:JOINTS])
    d = tuple(float(v) for v in np.asarray(parameters.d_mm) * f[:JOINTS])
    probe = tuple(float(v) * float(f[JOINTS]) for v in parameters.probe_mm)
    return a, d, (probe[0], probe[1], probe[2])


def at_temperatures(parameters: ParameterSet, readings_c: Sequence[float | None]) -> ParameterSet:
    """The set evaluated at sensor readings (°C, None = invalid); unchanged without a block."""
    thermal = parameters.terms.thermal
    if thermal is None:
        return parameters
    return replace(
        parameters, terms=replace(parameters.terms, thermal=thermal.at_sensors(readings_c))
    )


def at_uniform(parameters: ParameterSet, temperature_c: float) -> ParameterSet:
    """The set with every link and the probe at one temperature (°C)."""
    return at_temperatures(parameters, [temperature_c] * (JOINTS + 1))


def at_readings(parameters: ParameterSet, readings_c: Sequence[float] | None) -> ParameterSet:
    """None: unchanged; one value: every link at it; several: one per sensor."""
    if readings_c is None:
        return parameters
    if len(readings_c) == 1:
        return at_uniform(parameters, readings_c[0])
    return at_temperatures(parameters, readings_c)
