"""The probe library, and switching the live geometry to another probe.

A probe is only its tip offset in frame 6 (`probe_mm`) and its ball diameter, so activating one
makes a new version of the active parameter set with `probe_mm` replaced and activates that
version: every later point, stream message and capture uses the new probe, and the history
says when the probe changed. The new set is activated only if the set it was derived from is
still the active one, so a calibration activated meanwhile is never silently undone.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from aacmm_daemon.kinematics import ParameterSet, identify_probe
from aacmm_daemon.kinematics.parameters import PROBE_NAMES
from aacmm_daemon.kinematics.probe_axis import AXIS_EXTRA, probe_axis, unit_axis
from aacmm_daemon.services.artefacts import SEAT_KINDS
from aacmm_daemon.services.errors import InvalidInputError, NotFoundError
from aacmm_daemon.services.exports import joint_angles
from aacmm_daemon.services.observations import MIN_SEAT_POINTS, load_session
from aacmm_daemon.services.parameters import ParameterService
from aacmm_daemon.store import ConflictError, ParameterRecord, Probe, Store


@dataclass(frozen=True)
class ProbeActivation:
    probe: Probe
    parameter_set: ParameterRecord


@dataclass(frozen=True)
class ProbeCalibrationOutcome:
    """A probe-offset identification from one cone session, and what was done with it."""

    probe: Probe
    session_id: int
    starting_parameter_set_id: int
    previous_offset_mm: tuple[float, float, float]
    report: dict[str, Any]
    parameter_set: ParameterRecord | None


def with_probe(parameters: ParameterSet, offset_mm: Sequence[float]) -> ParameterSet:
    return parameters.with_values(dict(zip(PROBE_NAMES, map(float, offset_mm), strict=True)))


class ProbeService:
    """Probe library over the store, activation through the parameter service."""

    def __init__(self, store: Store, parameters: ParameterService) -> None:
        self._store = store
        self._parameters = parameters
        self._lock = threading.Lock()

    def probes(self) -> list[Probe]:
        return self._store.probes()

    def active(self) -> Probe | None:
        return self._store.active_probe()

    def probe(self, name: str) -> Probe:
        probe = self._store.probe(name)
        if probe is None:
            raise NotFoundError(f"the probe library has no probe named {name!r}")
        return probe

    def add(
        self,
        name: str,
        offset_mm: Sequence[float],
        ball_diameter_mm: float,
        axis: Sequence[float] | None = None,
    ) -> tuple[Probe, bool, ParameterRecord | None]:
        """Add a probe or update the one of that name: (probe, created, new active set).

        ``axis`` is the stylus direction in frame 6 from the arm towards the tip (normalised
        here; None: frame 6's z axis). Updating the active probe re-activates it, so the live
        geometry keeps matching it.
        """
        try:
            unit = None if axis is None else unit_axis(axis)
        except ValueError as exc:
            raise InvalidInputError(f"probe {name!r}: {exc}") from None
        with self._lock:
            existing = self._store.probe(name)
            probe = self._store.add_probe(name, offset_mm, ball_diameter_mm, unit)
            record = self._switch(probe) if probe.active else None
        return probe, existing is None, record

    def activate(self, name: str) -> ProbeActivation:
        """Select the probe and make the live geometry use its offset (atomically)."""
        with self._lock:
            probe = self.probe(name)
            record = self._switch(probe)
            selected = self._store.set_active_probe(name)
        if selected is None:
            raise NotFoundError(f"the probe {name!r} was removed while activating it")
        return ProbeActivation(selected, record)

    def _switch(self, probe: Probe) -> ParameterRecord:
        base_id, base = self._parameters.active()
        axis = unit_axis(probe.axis)
        if np.array_equal(base.probe_mm, probe.offset_mm) and probe_axis(base) == axis:
            return self._parameters.record(base_id)
        derived = with_probe(base, probe.offset_mm).with_extras(
            name=f"set {base_id} with probe {probe.name}",
            probe=probe.name,
            **{AXIS_EXTRA: list(axis)},
        )
        record = self._parameters.add(
            derived,
            source="probe",
            notes=f"parameter set {base_id} with the offset of probe {probe.name}",
        )

        def unchanged(active_id: int, _: ParameterSet) -> None:
            if active_id != base_id:
                raise ConflictError(
                    f"the active parameter set changed (to {active_id}) while probe "
                    f"{probe.name} was being activated: activate the probe again"
                )

        return self._parameters.activate(record.id, guard=unchanged)

    def calibrate(
        self, name: str, session_id: int, *, activate: bool = False
    ) -> ProbeCalibrationOutcome:
        """Identify the probe's offset from one cone session with the active arm geometry,
        store it on the probe, and activate the probe when asked. Blocking: run it in a thread."""
        probe = self.probe(name)
        session, points = load_session(self._store, session_id)
        if session.kind not in SEAT_KINDS:
            raise InvalidInputError(
                f"probe calibration needs a cone session (one seat touched in many "
                f"articulations); session {session_id} is of kind {session.kind!r}"
            )
        if len(points) < MIN_SEAT_POINTS:
            raise InvalidInputError(
                f"session {session_id} has {len(points)} point(s): touch the cone in several "
                "articulations first"
            )
        base_id, base = self._parameters.active()
        result = identify_probe(with_probe(base, probe.offset_mm), joint_angles(points))
        offset = tuple(float(v) for v in result.probe_mm)
        _, _, switched = self.add(name, offset, probe.ball_diameter_mm, probe.axis)
        record = self.activate(name).parameter_set if activate else switched
        return ProbeCalibrationOutcome(
            probe=self.probe(name),
            session_id=session_id,
            starting_parameter_set_id=base_id,
            previous_offset_mm=probe.offset_mm,
            report=result.to_dict(),
            parameter_set=record,
        )
