"""The arm's temperatures on the host: latest readings, drift since calibration, rate, gating.

Fed with decoded TEMPERATURE messages (protocol 1.1, SPEC section 19) and the host instant
they arrived; pure state, no I/O, so the receive path calls it from wherever it dispatches
frames. It decides three things:

- when the compensation must be rebuilt at new temperatures (a reading moved by at least
  APPLY_STEP_K since the last rebuild: per temperature update, never per frame);
- the drift: the largest difference of a link's temperature from the one the active set was
  calibrated at (its thermal block's `temperatures_c`, or the first readings after the set
  became active when it states none);
- the rate: the slope of the mean valid reading over the last RATE_WINDOW_S, K/min (unknown
  until RATE_MIN_SPAN_S of readings exist).

Above `max_drift_k` or `max_rate_k_per_min` the monitor warns (once per excursion); with
`refuse_triggers` the daemon then discards probe triggers, and says why.
"""

from __future__ import annotations

import logging
import threading
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from aacmm_daemon.kinematics import ParameterSet

log = logging.getLogger(__name__)

APPLY_STEP_K = 0.01
RATE_WINDOW_S = 60.0
RATE_MIN_SPAN_S = 10.0


@dataclass(frozen=True)
class TemperatureState:
    """What the API and the trigger gate see (°C, K, K/min; None where unknown)."""

    temperatures_c: tuple[float | None, ...] | None
    received_at: float | None
    reference_c: tuple[float, ...] | None
    drift_k: float | None
    rate_k_per_min: float | None
    refusal: str | None
    """Why the temperature is outside its limits (a warning); None while within them."""
    refuse_triggers: bool = False
    """Whether triggers are discarded while `refusal` is set (temperature_refuse_triggers)."""

    def to_dict(self) -> dict[str, object]:
        return {
            "temperatures_c": None if self.temperatures_c is None else list(self.temperatures_c),
            "reference_c": None if self.reference_c is None else list(self.reference_c),
            "drift_k": self.drift_k,
            "rate_k_per_min": self.rate_k_per_min,
            "out_of_limits": self.refusal is not None,
            "refusing_triggers": self.refusal is not None and self.refuse_triggers,
            "reason": self.refusal,
        }


class TemperatureMonitor:
    """Latest readings and the gating decision; thread-safe (reader thread writes, API reads).

    `interval_ms` is what the session asks a 1.1 arm for (0: it asks for no reports).
    """

    def __init__(
        self,
        *,
        max_drift_k: float | None = None,
        max_rate_k_per_min: float | None = None,
        refuse_triggers: bool = False,
        interval_ms: int = 0,
    ) -> None:
        self.max_drift_k = max_drift_k
        self.max_rate_k_per_min = max_rate_k_per_min
        self.refuse_triggers = refuse_triggers
        self.interval_ms = interval_ms
        self._lock = threading.Lock()
        self._readings: tuple[float | None, ...] | None = None
        self._received_at: float | None = None
        self._applied: tuple[float | None, ...] | None = None
        self._history: deque[tuple[float, float]] = deque()
        self._parameters: ParameterSet | None = None
        self._reference: tuple[float, ...] | None = None
        self._warned: str | None = None

    def set_parameters(self, parameters: ParameterSet) -> None:
        """The active set: its calibration temperatures become the drift reference."""
        thermal = parameters.terms.thermal
        with self._lock:
            self._parameters = parameters
            stated = None if thermal is None else thermal.temperatures_c
            self._reference = None if stated is None else tuple(stated)
            if self._reference is None and self._readings is not None:
                self._reference = self._link_temperatures(self._readings)

    def update(self, readings: Sequence[float | None], received_at: float) -> bool:
        """New sensor readings (°C, None = invalid); True when the compensation must follow."""
        values = tuple(readings)
        valid = [v for v in values if v is not None]
        with self._lock:
            self._readings, self._received_at = values, received_at
            if valid:
                self._history.append((received_at, sum(valid) / len(valid)))
            while self._history and received_at - self._history[0][0] > RATE_WINDOW_S:
                self._history.popleft()
            if self._reference is None:
                self._reference = self._link_temperatures(values)
            previous, self._applied = self._applied, values
            changed = previous is None or any(
                (a is None) != (b is None) or (a is not None and abs(a - b) >= APPLY_STEP_K)
                for a, b in zip(values, previous, strict=False)
            )
            if not changed:
                self._applied = previous
            state = self._state()
        self._log(state)
        return changed

    def _link_temperatures(self, readings: Sequence[float | None]) -> tuple[float, ...] | None:
        """Per link (and the probe) as the active set's thermal block reads the sensors."""
        parameters = self._parameters
        thermal = None if parameters is None else parameters.terms.thermal
        if thermal is None:
            valid = [v for v in readings if v is not None]
            return tuple(valid) if valid else None
        return thermal.at_sensors(readings).temperatures_c

    def _state(self) -> TemperatureState:
        drift = None
        current = None if self._readings is None else self._link_temperatures(self._readings)
        if current is not None and self._reference is not None:
            pairs = list(zip(current, self._reference, strict=False))
            drift = max((abs(a - b) for a, b in pairs), default=None)
        rate = None
        if len(self._history) >= 2:
            (t0, v0), (t1, v1) = self._history[0], self._history[-1]
            if t1 - t0 >= RATE_MIN_SPAN_S:
                rate = (v1 - v0) / (t1 - t0) * 60.0
        refusal = None
        if drift is not None and self.max_drift_k is not None and drift > self.max_drift_k:
            refusal = (
                f"the arm's temperature has moved {drift:.2f} K since its calibration "
                f"(limit {self.max_drift_k:g} K): recalibrate or wait for it to return"
            )
        elif (
            rate is not None
            and self.max_rate_k_per_min is not None
            and abs(rate) > self.max_rate_k_per_min
        ):
            refusal = (
                f"the arm's temperature changes by {rate:+.2f} K/min (limit "
                f"{self.max_rate_k_per_min:g} K/min): wait until it has warmed up"
            )
        return TemperatureState(
            self._readings,
            self._received_at,
            self._reference,
            drift,
            rate,
            refusal,
            self.refuse_triggers,
        )

    def _log(self, state: TemperatureState) -> None:
        if state.refusal != self._warned:
            if state.refusal is not None:
                log.warning("%s", state.refusal)
            elif self._warned is not None:
                log.info("the arm's temperature is back within its limits")
            self._warned = state.refusal

    def state(self) -> TemperatureState:
        with self._lock:
            return self._state()

    @property
    def readings(self) -> tuple[float | None, ...] | None:
        return self._readings

    def configure(
        self,
        *,
        max_drift_k: float | None,
        max_rate_k_per_min: float | None,
        refuse_triggers: bool,
        interval_ms: int,
    ) -> None:
        with self._lock:
            self.max_drift_k, self.max_rate_k_per_min = max_drift_k, max_rate_k_per_min
            self.refuse_triggers, self.interval_ms = refuse_triggers, interval_ms

    def trigger_refusal(self) -> str | None:
        """Why a probe trigger must be discarded now; None to accept it."""
        if not self.refuse_triggers:
            return None
        return self.state().refusal
