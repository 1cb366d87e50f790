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

import contextlib
import gc
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from threadpoolctl import ThreadpoolController

from aacmm_daemon.kinematics import ParameterSet
from aacmm_daemon.kinematics import identify as identify_geometry
from aacmm_daemon.kinematics.guidance import suggest_poses
from aacmm_daemon.kinematics.point_residuals import PointResiduals
from aacmm_daemon.kinematics.report_warnings import outliers as outliers_warning
from aacmm_daemon.kinematics.thermal import at_readings
from aacmm_daemon.services.errors import ActivationRefusedError, InvalidInputError, NotFoundError
from aacmm_daemon.services.observations import ObservationData, collect
from aacmm_daemon.services.parameters import ParameterService
from aacmm_daemon.services.traceability import traceability
from aacmm_daemon.store import CalibrationRecord, ParameterRecord, Store

_FIGURE = {True: "distance error", False: "artefact residual"}
_BLAS = ThreadpoolController()
"""Found once: looking the BLAS libraries up costs more than a small calibration."""


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """One BLAS thread inside the block, the thread counts put back after it.

    What `_BLAS.limit(limits=1)` does, without reading every library's full description
    first (version, architecture: 0.1 ms a calibration) when only the counts are needed.
    """
    libraries = _BLAS.lib_controllers
    counts = [library.num_threads for library in libraries]
    for library in libraries:
        library.set_num_threads(1)
    try:
        yield
    finally:
        for library, count in zip(libraries, counts, strict=True):
            library.set_num_threads(count)


def _identify_input(data: ObservationData) -> object:
    """Validation data for `identify`: a reference pair, or an observation set."""
    return data.references() if data.plain_references else data.observation_set()


@contextlib.contextmanager
def cycles_deferred() -> Iterator[None]:
    """No cyclic garbage collection while a calibration builds and stores its report.

    A report's thousands of per-point dicts and lists (made when the response body is
    written; the service keeps them as columns) set off a collection every 700 of them (1.2
    ms a calibration at the median), now and then a full one over the daemon's whole heap
    (100 ms); they hold no cycles and are freed by reference counting once the response is
    written, so a collection after that (the route defers it until then) finds nothing left
    to promote. Nesting and other threads are safe: only the call that found
    collection enabled enables it again.
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def _label_points(report: dict[str, Any], data: ObservationData) -> None:
    """Give the report's points their session and point ids, so a client can delete one."""
    points: PointResiduals = report["points"]
    sessions, ids = data.point_ids()
    if len(ids) != len(points):
        return
    report["points"] = points = points.labelled(sessions, ids)
    if not any(w["code"] == "outliers" for w in report["warnings"]):
        return
    robust = report["robust"]
    relabelled = outliers_warning(points.flagged(), robust["mode"], robust["applied"])
    report["warnings"] = [
        relabelled if w["code"] == "outliers" and relabelled else w for w in report["warnings"]
    ]


EncoderSteps = Callable[[], Sequence[float] | None]
"""The connected (or last) arm's encoder step per joint, degrees; None before any arm."""


class CalibrationService:
    """Runs `identify` on sessions; blocking, so call `run` from a worker thread."""

    def __init__(
        self, store: Store, parameters: ParameterService, encoder_steps: EncoderSteps = lambda: None
    ) -> None:
        self._store = store
        self._parameters = parameters
        self._encoder_steps = encoder_steps

    @cycles_deferred()
    def run(
        self,
        session_ids: Sequence[int],
        validation_session_ids: Sequence[int] = (),
        free: Sequence[str] | None = None,
        *,
        robust: str = "auto",
        reference_uncertainty_mm: float | None = None,
        operator: str | None = None,
        model: str | None = None,
        temperatures_c: Sequence[float] | None = None,
        joint_resolution_deg: float | Sequence[float] | None = None,
    ) -> CalibrationRecord:
        """Identify from sessions of any kinds, then store the candidate set and the report.

        Reference points alone go to `identify` as (q_deg, reference_mm), as in the paper;
        any artefact, or an uncertainty stated with a session, makes it an observation set.
        `reference_uncertainty_mm` is the reference instrument's standard uncertainty for the
        reference points whose session states none. `joint_resolution_deg` (default: the
        arm's encoder steps) is what the outlier rule allows for quantization (robust.py).
        CalibrationError escapes (a 422).
        """
        fit_ids, check_ids = list(session_ids), list(validation_session_ids)
        nominal_id, nominal = self._parameters.active()
        nominal = at_readings(nominal, temperatures_c)
        fit = collect(self._store, fit_ids, nominal)
        validation = collect(self._store, check_ids, nominal) if check_ids else None
        steps = self._encoder_steps() if joint_resolution_deg is None else joint_resolution_deg
        options: dict[str, Any] = {"robust": robust, "joint_resolution_deg": steps}
        if validation is not None:
            options["validation"] = _identify_input(validation)
        if free is not None:
            options["free"] = list(free)
        options["model"] = model
        # One BLAS thread: a second one costs 1.4-2.2x the CPU for no gain on these sizes, and
        # the live stream and the HTTP server need the other core.
        with one_blas_thread():
            if fit.plain_references and not fit.states_uncertainty:
                result = identify_geometry(
                    nominal, *fit.references(), uncertainty_mm=reference_uncertainty_mm, **options
                )
            else:
                document = fit.observation_set()
                if reference_uncertainty_mm is not None:
                    document["uncertainty_mm"] = {"reference": reference_uncertainty_mm}
                result = identify_geometry(nominal, observations=document, **options)
        sessions = ", ".join(str(i) for i in fit_ids)
        candidate = result.parameters.with_extras(
            name=f"calibration of session {sessions}", nominal_parameter_set_id=nominal_id
        )
        body = result.to_dict(point_columns=True)
        _label_points(body, fit)
        artefacts = fit.artefacts + ([] if validation is None else validation.artefacts)
        checked = (
            {}
            if validation is None
            else {"validation_observations": [c.to_dict() for c in validation.contributions]}
        )

        def report(parameter_set_id: int) -> dict[str, Any]:
            """The report naming the set it produced (the store calls it with the new id)."""
            return {
                **body,
                "nominal_parameter_set_id": nominal_id,
                "observations": [c.to_dict() for c in fit.contributions],
                **traceability(
                    operator=operator,
                    sessions=artefacts,
                    parameter_sets={"nominal": nominal_id, "identified": parameter_set_id},
                ),
                **checked,
            }

        return self._parameters.add_calibrated(
            candidate,
            f"identified from session {sessions} starting from set {nominal_id}",
            report,
            fit_ids,
            check_ids,
        )

    def guide(
        self, session_id: int, *, count: int = 10, uncertainty_mm: float = 0.005
    ) -> dict[str, Any]:
        """The next poses to capture in a session (kinematics.guidance), for the active set."""
        found = self._store.calibration_session(session_id)
        if found is None:
            raise NotFoundError(f"session {session_id} does not exist")
        _, points = found
        parameter_set_id, active = self._parameters.active()
        with one_blas_thread():
            found = suggest_poses(active, points.q_deg, count=count, uncertainty_mm=uncertainty_mm)
        return {"session_id": session_id, "parameter_set_id": parameter_set_id, **found.to_dict()}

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
