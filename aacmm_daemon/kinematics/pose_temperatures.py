"""Observations taken at different temperatures: each group of poses sees the arm at its own.

A reference point may state the temperature the arm was at when it was taken (one value for
every link, or one per sensor of the thermal block). The parameter set being fitted is the
same for all of them, with its lengths at the reference temperature; each group of poses
evaluates it at its own readings (thermal.py). Data spanning several temperatures is what
separates a link's expansion coefficient from its lengths (error_model.py), and the
structural analysis sees that: its generic poses are spread over the same temperatures.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.jacobian import PARAMETER_COUNT
from aacmm_daemon.kinematics.model_jacobian import model_jacobian
from aacmm_daemon.kinematics.parameters import ParameterSet
from aacmm_daemon.kinematics.thermal import at_readings

State = tuple[float, ...] | None
"""Sensor readings of one group (°C; one value: every link), or None: the set's own state."""


def parse_state(value: object, where: str) -> State:
    if value is None:
        return None
    values = [value] if isinstance(value, int | float) and not isinstance(value, bool) else value
    try:
        readings = tuple(float(v) for v in values)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise CalibrationError(f"{where}: temperatures_c must be °C values") from None
    if not readings or not all(math.isfinite(v) and -40.0 <= v <= 85.0 for v in readings):
        raise CalibrationError(f"{where}: temperatures_c must be -40..85 °C, got {value!r}")
    return readings


class TemperatureGroups:
    """The poses of one block grouped by the temperature they were taken at."""

    def __init__(self, temperatures: Sequence[object] | None, poses: int, label: str) -> None:
        if temperatures is None:  # all at the set's own state: no loop over the poses
            self.states: tuple[State, ...] = (None,) if poses else ()
            self._members = np.zeros(poses, dtype=int)
            self.per_pose: tuple[State, ...] = (None,) * poses
            return
        if len(temperatures) != poses:
            raise CalibrationError(f"{label}: {len(temperatures)} temperatures for {poses} poses")
        states = [parse_state(t, f"{label}: pose {i + 1}") for i, t in enumerate(temperatures)]
        self.states = tuple(dict.fromkeys(states))
        index = {state: k for k, state in enumerate(self.states)}
        self._members = np.array([index[s] for s in states], dtype=int)
        self.per_pose = tuple(states)

    def split(self, parameters: ParameterSet) -> Iterator[tuple[ParameterSet, np.ndarray | slice]]:
        """(the set at a group's temperatures, that group's poses) for every group; one group
        is all poses, as a slice (a view, not a copy, of every pose array)."""
        if len(self.states) == 1:
            yield at_readings(parameters, self.states[0]), slice(None)
            return
        for k, state in enumerate(self.states):
            rows = np.flatnonzero(self._members == k)
            yield at_readings(parameters, state), rows

    def jacobian(self, parameters: ParameterSet, q_rad: np.ndarray) -> tuple[np.ndarray, ...]:
        """model_jacobian over all poses, each group at its temperatures."""
        if len(self.states) == 1:
            return model_jacobian(at_readings(parameters, self.states[0]), q_rad)
        points = np.empty((3, q_rad.shape[0]))
        jac = np.empty((len(parameters.names), 3, q_rad.shape[0]))
        for arm, rows in self.split(parameters):
            points[:, rows], jac[:, :, rows] = model_jacobian(arm, q_rad[rows])
        return points, jac

    def structural_jacobian(self, parameters: ParameterSet, q_rad: np.ndarray) -> np.ndarray:
        """(K, 3, N) for the structural analysis: these temperatures spread round robin over
        the poses for the block terms, the DH columns at the set's own state. A few kelvin
        change no dependency between DH parameters, but they would turn the exact ones (eq.
        7-8) into near ones a part in 10^4 apart; the CTEs are separable only through the
        spread of temperatures, which their columns keep."""
        spread = [self.states[i % len(self.states)] for i in range(q_rad.shape[0])]
        _, jac = TemperatureGroups(spread, q_rad.shape[0], "generic poses").jacobian(
            parameters, q_rad
        )
        if len(self.states) > 1:
            jac[:PARAMETER_COUNT] = model_jacobian(parameters, q_rad)[1][:PARAMETER_COUNT]
        return jac
