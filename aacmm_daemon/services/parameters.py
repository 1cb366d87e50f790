"""Versioned parameter sets: which one compensates the live points, and switching safely.

The store's activation log is the truth about which set is active; the pipeline holds a copy
for the hot path. Activation updates both under one lock, store first (durable before the
request is answered), and puts the store back if the pipeline refuses the set, so the two
never disagree about which set computed a point.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from aacmm_daemon.kinematics import ParameterSet, ParameterSetError
from aacmm_daemon.services.errors import InvalidInputError, NotFoundError
from aacmm_daemon.store import CalibrationRecord, ParameterRecord, Store

if TYPE_CHECKING:
    from aacmm_daemon.driver import CompensationModel

ActivationGuard = Callable[[int, ParameterSet], None]
"""Called under the activation lock with the active (id, set); raise to refuse."""

LENGTH_LIMIT_MM = 1e6
"""A kilometre: no arm has a longer link or probe. Within it the forward kinematics cannot
overflow, so an active set always gives finite points (a stream cannot carry infinity)."""


def require_usable(parameter_set_id: int, parameters: ParameterSet) -> None:
    """Refuse a set that would compensate points to absurd (or infinite) coordinates."""
    lengths = np.abs(np.concatenate([parameters.a_mm, parameters.d_mm, parameters.probe_mm]))
    if lengths.max() > LENGTH_LIMIT_MM:
        raise InvalidInputError(
            f"parameter set {parameter_set_id} has a length of {lengths.max():.6g} mm, beyond "
            f"the {LENGTH_LIMIT_MM:g} mm any arm could have: it cannot be activated"
        )


class ParameterService:
    """Parameter-set history, upload, activation and rollback."""

    def __init__(self, store: Store, model: CompensationModel) -> None:
        """``model`` is the one holder of the active set, the link's too."""
        self._store = store
        self._model = model
        self._lock = threading.Lock()
        self._parsed: dict[int, ParameterSet] = {}

    def ensure_active(self, nominal: ParameterSet) -> ParameterRecord:
        """On a fresh database store `nominal` (id 1) and activate it; then load the active set."""
        with self._lock:
            record = self._store.active_parameter_set()
            if record is None:
                history = self._store.parameter_sets()
                first = (
                    history[0]
                    if history
                    else self._store.add_parameter_set(
                        nominal.to_dict(), source="nominal", notes="seeded at first start"
                    )
                )
                record = self._store.activate_parameter_set(first.id)
                if record is None:
                    raise NotFoundError(f"parameter set {first.id} vanished while activating it")
            self._model.set(record.id, self._parse(record))
            return record

    def record(self, parameter_set_id: int) -> ParameterRecord:
        record = self._store.parameter_set(parameter_set_id)
        if record is None:
            raise NotFoundError(f"parameter set {parameter_set_id} does not exist")
        return record

    def parameter_set(self, parameter_set_id: int) -> ParameterSet:
        """The parsed set; sets are never edited, so parsing once per id is enough."""
        cached = self._parsed.get(parameter_set_id)
        return cached if cached is not None else self._parse(self.record(parameter_set_id))

    def active(self) -> tuple[int, ParameterSet]:
        """The set compensating live points now (the link's, no store round trip)."""
        return self._model.parameters

    def upload(self, document: Mapping[str, Any], notes: str = "") -> ParameterRecord:
        """Validate a parameter-set JSON document and add it as a new, inactive version."""
        try:
            parameters = ParameterSet.from_dict(document)
        except ParameterSetError as exc:
            raise InvalidInputError(f"not a usable parameter set: {exc}") from exc
        return self.add(parameters, source="upload", notes=notes)

    def add(self, parameters: ParameterSet, *, source: str, notes: str = "") -> ParameterRecord:
        record = self._store.add_parameter_set(parameters.to_dict(), source=source, notes=notes)
        self._parsed[record.id] = parameters
        return record

    def add_calibrated(
        self,
        parameters: ParameterSet,
        notes: str,
        report: Callable[[int], Mapping[str, Any]],
        session_ids: Sequence[int],
        validation_session_ids: Sequence[int],
    ) -> CalibrationRecord:
        """Add a calibration's set with its report (`report(set id)`) in one durable commit."""
        record, calibration = self._store.add_calibration_with_set(
            parameters.to_dict(), notes, report, session_ids, validation_session_ids
        )
        self._parsed[record.id] = parameters
        return calibration

    def activate(
        self, parameter_set_id: int, guard: ActivationGuard | None = None
    ) -> ParameterRecord:
        """Make a stored set the active one (also a rollback); atomic for the live points."""
        parameters = self.parameter_set(parameter_set_id)
        require_usable(parameter_set_id, parameters)
        with self._lock:
            active_id, active = self._model.parameters
            if guard is not None and active_id != parameter_set_id:
                guard(active_id, active)
            record = self._store.activate_parameter_set(parameter_set_id)
            if record is None:
                raise NotFoundError(f"parameter set {parameter_set_id} does not exist")
            try:
                self._model.set(parameter_set_id, parameters)
            except BaseException:
                self._store.activate_parameter_set(active_id)
                raise
            return record

    def _parse(self, record: ParameterRecord) -> ParameterSet:
        try:
            parameters = ParameterSet.from_dict(record.parameters)
        except ParameterSetError as exc:
            raise InvalidInputError(
                f"stored parameter set {record.id} cannot be used: {exc}"
            ) from exc
        self._parsed[record.id] = parameters
        return parameters
