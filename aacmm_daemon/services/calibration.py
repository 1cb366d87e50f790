"""Calibration runs on captured sessions, and the guarded activation of their results.

A run identifies the geometry starting from the ACTIVE set (the best knowledge of this arm so
far) from one or more sessions of any kinds (reference points, cones, length bars, spheres),
and stores the report and the resulting set as a new, inactive version. Activation compares
the candidate with the active set on the same validation data (the validation sessions, or the
calibration sessions themselves when the run had none): the rms distance error for reference
points, the artefact consistency figure otherwise (see `observations`). A candidate that does
worse is refused unless forced: a technician should not make the arm worse by mistake.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from aacmm_daemon.kinematics import ParameterSet
from aacmm_daemon.kinematics import identify as identify_geometry
from aacmm_daemon.kinematics.thermal import at_readings
from aacmm_daemon.services.errors import ActivationRefusedError, InvalidInputError, NotFoundError
from aacmm_daemon.services.observations import ObservationData, collect
from aacmm_daemon.services.parameters import ParameterService
from aacmm_daemon.store import CalibrationRecord, ParameterRecord, Store

_FIGURE = {True: "distance error", False: "artefact residual"}


def _identify_input(data: ObservationData) -> object:
    """Validation data for `identify`: a reference pair, or an observation set."""
    return data.references() if data.plain_references else data.observation_set()


class CalibrationService:
    """Runs `identify` on sessions; blocking, so call `run` from a worker thread."""

    def __init__(self, store: Store, parameters: ParameterService) -> None:
        self._store = store
        self._parameters = parameters

    def run(
        self,
        session_ids: Sequence[int],
        validation_session_ids: Sequence[int] = (),
        free: Sequence[str] | None = None,
        *,
        model: str | None = None,
        temperatures_c: Sequence[float] | None = None,
    ) -> CalibrationRecord:
        """Identify from sessions of any kinds, then store the candidate set and the report.

        Reference points alone go to `identify` as (q_deg, reference_mm), as in the paper;
        any artefact makes it an observation set. CalibrationError escapes (a 422).
        """
        fit_ids, check_ids = list(session_ids), list(validation_session_ids)
        nominal_id, nominal = self._parameters.active()
        nominal = at_readings(nominal, temperatures_c)
        fit = collect(self._store, fit_ids, nominal)
        validation = collect(self._store, check_ids, nominal) if check_ids else None
        options: dict[str, Any] = {}
        if validation is not None:
            options["validation"] = _identify_input(validation)
        if free is not None:
            options["free"] = list(free)
        options["model"] = model
        if fit.plain_references:
            result = identify_geometry(nominal, *fit.references(), **options)
        else:
            result = identify_geometry(nominal, observations=fit.observation_set(), **options)
        sessions = ", ".join(str(i) for i in fit_ids)
        candidate = result.parameters.with_extras(
            name=f"calibration of session {sessions}", nominal_parameter_set_id=nominal_id
        )
        record = self._parameters.add(
            candidate,
            source="calibration",
            notes=f"identified from session {sessions} starting from set {nominal_id}",
        )
        report = {
            **result.to_dict(),
            "nominal_parameter_set_id": nominal_id,
            "observations": [c.to_dict() for c in fit.contributions],
        }
        if validation is not None:
            report["validation_observations"] = [c.to_dict() for c in validation.contributions]
        return self._store.add_calibration(report, fit_ids, check_ids, record.id)

    def record(self, calibration_id: int) -> CalibrationRecord:
        record = self._store.calibration(calibration_id)
        if record is None:
            raise NotFoundError(f"calibration {calibration_id} does not exist")
        return record

    def activate(self, calibration_id: int, *, force: bool = False) -> ParameterRecord:
        """Activate the calibration's set unless it fits the validation data worse."""
        calibration = self.record(calibration_id)
        if calibration.parameter_set_id is None:
            raise InvalidInputError(f"calibration {calibration_id} produced no parameter set")
        check_ids = calibration.validation_session_ids or calibration.session_ids
        candidate = self._parameters.parameter_set(calibration.parameter_set_id)

        def compare(active_id: int, active: ParameterSet) -> None:
            if force:
                return
            data = collect(self._store, check_ids, active)
            candidate_rms = data.consistency_rms_mm(candidate)
            active_rms = data.consistency_rms_mm(active)
            if candidate_rms > active_rms:
                sessions = ", ".join(str(s) for s in check_ids)
                raise ActivationRefusedError(
                    f"calibration {calibration_id} is worse than the active parameter set "
                    f"{active_id} on session {sessions}: rms {_FIGURE[data.reference_only]} "
                    f"{candidate_rms:.6f} mm against {active_rms:.6f} mm; "
                    "activate with force=true to use it anyway",
                    candidate_rms_mm=candidate_rms,
                    active_rms_mm=active_rms,
                )

        return self._parameters.activate(calibration.parameter_set_id, guard=compare)
