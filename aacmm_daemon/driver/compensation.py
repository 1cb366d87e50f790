"""Compensation engine: encoder counts to joint angles to probe points with the active set.

The active parameter set travels as one immutable `ActiveModel`, held by one
`CompensationModel` that the daemon gives to both the link (which reads it once per batch, so
every point in a batch is computed wholly with one set) and the parameter service (which
swaps it).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from aacmm_daemon.driver.points import Point, PointBatch
from aacmm_daemon.driver.temperature import TemperatureMonitor
from aacmm_daemon.kinematics import ForwardModel, ParameterSet
from aacmm_daemon.kinematics.probe_axis import AxisModel
from aacmm_daemon.kinematics.thermal import at_temperatures
from firmware_protocol.messages import ENCODER_ERROR_MASK, JOINTS

log = logging.getLogger(__name__)

SCALAR_MAX = 12
"""Batches up to this size take the pure-Python path: below it numpy's per-call overhead
costs more than the arithmetic (measured by benchmarks/driver_pipeline.py)."""


class CompensationError(ValueError):
    """The device reported an encoder resolution no angle can be computed from."""


@dataclass(frozen=True, slots=True)
class ActiveModel:
    """A parameter set, its id and its compiled forward and probe-axis models: swapped as one
    reference, so a point's position and direction always come from the same set."""

    parameter_set_id: int
    parameters: ParameterSet
    model: ForwardModel
    axis: AxisModel

    @classmethod
    def build(cls, parameter_set_id: int, parameters: ParameterSet) -> ActiveModel:
        if not isinstance(parameters, ParameterSet):
            raise TypeError(f"expected a ParameterSet, got {type(parameters).__name__}")
        return cls(
            int(parameter_set_id), parameters, ForwardModel(parameters), AxisModel(parameters)
        )

    def at_temperatures(self, readings_c: Sequence[float | None]) -> ActiveModel:
        """The same set, its forward model at these sensor readings (thermal block; once per
        temperature update, not per frame). Without a thermal block: unchanged."""
        if self.parameters.terms.thermal is None:
            return self
        warm = at_temperatures(self.parameters, readings_c)
        return ActiveModel(
            self.parameter_set_id, self.parameters, ForwardModel(warm), AxisModel(warm)
        )


class CompensationModel:
    """The one holder of the active parameter set and of the arm's latest temperatures;
    swapping the compiled model is one reference assignment.

    A set with a thermal block is compiled at the latest readings, once per temperature update
    (when they moved by TemperatureMonitor's step), never per frame.
    """

    def __init__(self, parameters: ParameterSet | None = None, parameter_set_id: int = 0) -> None:
        self._active = ActiveModel.build(
            parameter_set_id, ParameterSet.nominal() if parameters is None else parameters
        )
        self.temperatures = TemperatureMonitor()
        self.temperatures.set_parameters(self._active.parameters)
        self._lock = threading.Lock()  # a parameter swap and a temperature update

    @property
    def active(self) -> ActiveModel:
        """The active (id, set, forward model): read it once per batch."""
        return self._active

    @property
    def parameters(self) -> tuple[int, ParameterSet]:
        active = self._active
        return active.parameter_set_id, active.parameters

    def set(self, parameter_set_id: int, parameters: ParameterSet) -> None:
        """Atomic swap: the next batch is computed wholly with the new set."""
        model = ActiveModel.build(parameter_set_id, parameters)
        with self._lock:
            self.temperatures.set_parameters(parameters)
            readings = self.temperatures.readings
            self._active = model if readings is None else model.at_temperatures(readings)
        log.info("active parameter set is now %d", parameter_set_id)

    def set_temperatures(self, readings: Sequence[float | None], received_at: float) -> None:
        """New arm temperatures: the compensation follows when they moved (thermal block)."""
        with self._lock:
            if self.temperatures.update(readings, received_at):
                self._active = self._active.at_temperatures(readings)


def encoder_error_joints(flags: int) -> list[int]:
    """Joint numbers (1..6) whose encoder-error bit is set in ``flags``."""
    return [j + 1 for j in range(JOINTS) if flags & (1 << (8 + j))]


class Compensator:
    """Counts to angles for one connected device (its counts per revolution)."""

    def __init__(self, counts_per_rev: Sequence[int], scalar_max: int = SCALAR_MAX) -> None:
        cpr = tuple(int(c) for c in counts_per_rev)
        if len(cpr) != JOINTS or min(cpr) < 2:
            raise CompensationError(
                f"the arm reported counts per revolution {cpr}; expected {JOINTS} values of at "
                "least 2 — its encoder configuration is broken"
            )
        self.counts_per_rev = cpr
        self.scalar_max = scalar_max
        self._cpr = np.array(cpr, dtype=np.int64)
        self._scale = 360.0 / self._cpr
        self._scales = tuple(360.0 / c for c in cpr)

    def joint_angles(self, counts: np.ndarray) -> np.ndarray:
        """(N, 6) counts -> (N, 6) degrees in (-180, 180]."""
        q = (np.asarray(counts, dtype=np.int64) % self._cpr) * self._scale
        q[q > 180.0] -= 360.0
        return q

    def _angles_one(self, counts: Sequence[int]) -> list[float]:
        q = [(c % n) * s for c, n, s in zip(counts, self.counts_per_rev, self._scales, strict=True)]
        return [a - 360.0 if a > 180.0 else a for a in q]

    def batch(
        self,
        samples: np.ndarray,
        device_time_us: np.ndarray,
        host_time: np.ndarray,
        active: ActiveModel,
    ) -> tuple[PointBatch | None, int]:
        """Points for SAMPLE records and how many were refused for an encoder error."""
        flags = samples["flags"]
        refused = 0
        if int(np.bitwise_or.reduce(flags)) & ENCODER_ERROR_MASK:
            keep = (flags & ENCODER_ERROR_MASK) == 0
            refused = flags.shape[0] - int(np.count_nonzero(keep))
            samples, device_time_us, host_time = (
                samples[keep],
                device_time_us[keep],
                host_time[keep],
            )
            flags = samples["flags"]
        n = samples.shape[0]
        if n == 0:
            return None, refused
        counts = samples["counts"]
        if n <= self.scalar_max:
            point, direction = active.model.point_deg, active.axis.ijk_deg
            angles = [self._angles_one(row) for row in counts.tolist()]
            q_deg = np.array(angles)
            xyz = np.array([point(q) for q in angles])
            ijk = np.array([direction(q) for q in angles])
        else:
            q_deg = self.joint_angles(counts)
            q_rad = np.radians(q_deg)
            # A set whose numbers overflow gives non-finite points, which the API and the
            # stream refuse and count: that is the report, not a RuntimeWarning per batch.
            with np.errstate(over="ignore", invalid="ignore"):
                xyz = active.model.points_rad(q_rad)
                ijk = active.axis.ijk_rad(q_rad)
        batch = PointBatch(
            active.parameter_set_id,
            samples["seq"].copy(),
            np.ascontiguousarray(device_time_us, dtype=np.int64),
            np.ascontiguousarray(host_time, dtype=np.float64),
            counts.copy(),
            q_deg,
            xyz,
            flags.copy(),
            ijk,
        )
        return batch, refused

    def point(
        self,
        seq: int,
        device_time_us: int,
        host_time: float,
        counts: Sequence[int],
        flags: int,
        active: ActiveModel,
    ) -> Point | None:
        """One point on the scalar path (a probe trigger); None when an encoder is in error."""
        if flags & ENCODER_ERROR_MASK:
            return None
        q = self._angles_one(counts)
        x, y, z = active.model.point_deg(q)
        return Point(
            seq=seq,
            device_time_us=device_time_us,
            host_time=host_time,
            counts=tuple(int(c) for c in counts),
            q_deg=tuple(q),
            x_mm=x,
            y_mm=y,
            z_mm=z,
            parameter_set_id=active.parameter_set_id,
            flags=flags,
            ijk=active.axis.ijk_deg(q),
        )
