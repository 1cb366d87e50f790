"""The arm's metrological history in the store: parameter sets, their activations, and the
calibrations and verifications computed from sessions (see `Store` for the guarantees)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

from aacmm_daemon.store import parameter_sets, results, values
from aacmm_daemon.store.database import Database
from aacmm_daemon.store.records import (
    Activation,
    CalibrationRecord,
    ParameterRecord,
    VerificationRecord,
)


class History:
    """The `Store` methods of parameter sets, calibrations and verifications."""

    _db: Database
    _clock: Callable[[], float]

    # Parameter sets

    def add_parameter_set(
        self,
        parameters: Mapping[str, Any],
        source: str,
        notes: str = "",
        calibration_id: int | None = None,
    ) -> ParameterRecord:
        """Add a new (inactive) version; `parameters` is the parameter-set JSON object."""
        return self._db.write(
            parameter_sets.add_parameter_set,
            self._clock,
            values.dump_json("parameters", values.mapping("parameters", parameters)),
            values.text("source", source),
            values.text("notes", notes, empty=True),
            values.optional_integer("calibration_id", calibration_id),
        )

    def parameter_sets(self, after: int = 0, limit: int | None = None) -> list[ParameterRecord]:
        return self._db.read(parameter_sets.list_parameter_sets, *values.page(after, limit))

    def parameter_set(self, parameter_set_id: int) -> ParameterRecord | None:
        return self._db.read(
            parameter_sets.get_parameter_set, values.integer("parameter_set_id", parameter_set_id)
        )

    def activate_parameter_set(self, parameter_set_id: int) -> ParameterRecord | None:
        """Make this set the only active one and log it; None if there is no such set."""
        return self._db.write(
            parameter_sets.activate,
            self._clock,
            values.integer("parameter_set_id", parameter_set_id),
        )

    def active_parameter_set(self) -> ParameterRecord | None:
        return self._db.read(parameter_sets.active_parameter_set)

    def activations(self) -> list[Activation]:
        """Every activation, oldest first."""
        return self._db.read(parameter_sets.list_activations)

    # Calibrations and verifications

    def add_calibration(
        self,
        report: Mapping[str, Any],
        session_ids: Sequence[int],
        validation_session_ids: Sequence[int],
        parameter_set_id: int | None,
    ) -> CalibrationRecord:
        return self._db.write(
            results.add_calibration,
            self._clock,
            values.dump_json("report", values.mapping("report", report), report=True),
            values.integers("session_ids", session_ids),
            values.integers("validation_session_ids", validation_session_ids),
            values.optional_integer("parameter_set_id", parameter_set_id),
        )

    def add_calibration_with_set(
        self,
        parameters: Mapping[str, Any],
        notes: str,
        report: Callable[[int], Mapping[str, Any]],
        session_ids: Sequence[int],
        validation_session_ids: Sequence[int],
    ) -> tuple[ParameterRecord, CalibrationRecord]:
        """Add the set a calibration identified (source "calibration") and its report in one
        transaction, linked both ways: one durable commit, and never a set without its report.

        `report(parameter_set_id)` gives the report, which names the new set: it is called
        inside the transaction that allotted the id (on the thread running the write), and
        checked there.
        The returned calibration holds that document itself, not a parse of what was written,
        unless something in it had to be converted (arrays): so give JSON types (dict with
        str keys, list, str, int, float, bool, None) and it equals what a read gives. Its
        `points` may also be entries held as columns (report_points.PointColumns, such as
        kinematics' PointResiduals), stored without making a dict of each.
        """
        return self._db.write(
            results.add_calibration_with_set,
            self._clock,
            values.dump_json("parameters", values.mapping("parameters", parameters)),
            values.text("notes", notes, empty=True),
            report,
            values.integers("session_ids", session_ids),
            values.integers("validation_session_ids", validation_session_ids),
        )

    def calibration(self, calibration_id: int) -> CalibrationRecord | None:
        return self._db.read(
            results.get_calibration, values.integer("calibration_id", calibration_id)
        )

    def calibrations(self, after: int = 0, limit: int | None = None) -> list[CalibrationRecord]:
        return self._db.read(results.list_calibrations, *values.page(after, limit))

    def add_verification(
        self,
        session_id: int,
        parameter_set_id: int | None,
        kind: str,
        result: Mapping[str, Any],
    ) -> VerificationRecord:
        return self._db.write(
            results.add_verification,
            self._clock,
            values.integer("session_id", session_id),
            values.optional_integer("parameter_set_id", parameter_set_id),
            values.text("kind", kind),
            values.dump_json("result", values.mapping("result", result), report=True),
        )

    def verifications(
        self, session_id: int | None = None, after: int = 0, limit: int | None = None
    ) -> list[VerificationRecord]:
        """Oldest first; those that used `session_id` (any of a plan's sessions) if given."""
        return self._db.read(
            results.list_verifications,
            values.optional_integer("session_id", session_id),
            *values.page(after, limit),
        )

    def verification(self, verification_id: int) -> VerificationRecord | None:
        return self._db.read(
            results.get_verification, values.integer("verification_id", verification_id)
        )
