"""Parameter sets and activation, calibrations, verifications and the probe library."""

from __future__ import annotations

import numpy as np
import pytest

from aacmm_daemon.store import (
    InvalidRecordError,
    MissingRecordError,
    Store,
)

NOMINAL = {
    "model": "dh",
    "joints": [{"a_mm": 0, "d_mm": 376, "theta_deg": 0, "alpha_deg": -90}] * 6,
    "probe_mm": [0, 0, 98],
}


def test_parameter_sets_are_versioned_and_one_is_active(store: Store) -> None:
    assert store.active_parameter_set() is None
    nominal = store.add_parameter_set(NOMINAL, "nominal", notes="Table 1")
    assert (nominal.parameters, nominal.source, nominal.notes, nominal.active) == (
        NOMINAL,
        "nominal",
        "Table 1",
        False,
    )
    fitted = store.add_parameter_set({**NOMINAL, "probe_mm": [0, 0, 98.1]}, "calibration")
    activated = store.activate_parameter_set(nominal.id)
    assert activated is not None and activated.active
    assert store.active_parameter_set() == activated
    store.activate_parameter_set(fitted.id)
    assert [p.active for p in store.parameter_sets()] == [False, True]
    assert store.active_parameter_set().id == fitted.id  # type: ignore[union-attr]
    assert store.parameter_set(nominal.id).active is False  # type: ignore[union-attr]
    store.activate_parameter_set(fitted.id)
    history = store.activations()
    assert [a.parameter_set_id for a in history] == [nominal.id, fitted.id, fitted.id]
    assert history[0].activated <= history[1].activated <= history[2].activated
    assert store.activate_parameter_set(999) is None
    assert store.parameter_set(999) is None
    assert len(store.activations()) == 3
    assert nominal.to_dict()["parameters"] == NOMINAL


def test_parameter_set_inputs_are_checked(store: Store) -> None:
    with pytest.raises(InvalidRecordError, match="parameters must be a JSON object"):
        store.add_parameter_set([1, 2], "import")  # type: ignore[arg-type]
    with pytest.raises(InvalidRecordError, match="source must not be empty"):
        store.add_parameter_set(NOMINAL, "")
    with pytest.raises(MissingRecordError, match="calibration 3 does not exist"):
        store.add_parameter_set(NOMINAL, "calibration", calibration_id=3)
    assert store.parameter_sets() == []


def test_calibrations_keep_their_sessions_and_link_their_parameter_set(store: Store) -> None:
    fit = [store.create_session(f"fit {i}", kind="reference").id for i in range(2)]
    validation = store.create_session("validation", kind="reference").id
    report = {
        "rank": 23,
        "free": ["a1", "d1"],
        "singular_values": np.array([3.0, 2.0, 1.0e-9]),
        "residuals": {"after": {"distance": {"rms_mm": np.float64(0.012)}}},
    }
    calibration = store.add_calibration(report, fit, [validation], parameter_set_id=None)
    assert calibration.session_ids == tuple(fit)
    assert calibration.validation_session_ids == (validation,)
    assert calibration.report["singular_values"] == [3.0, 2.0, 1.0e-9]
    assert calibration.parameter_set_id is None
    produced = store.add_parameter_set(NOMINAL, "calibration", calibration_id=calibration.id)
    assert produced.calibration_id == calibration.id
    linked = store.calibration(calibration.id)
    assert linked is not None and linked.parameter_set_id == produced.id
    assert store.calibrations() == [linked]
    assert linked.to_dict()["session_ids"] == fit

    later = store.add_parameter_set(NOMINAL, "calibration")
    second = store.add_calibration({"rank": 25}, [], [], parameter_set_id=later.id)
    assert second.parameter_set_id == later.id
    assert store.parameter_set(later.id).calibration_id == second.id  # type: ignore[union-attr]
    assert store.calibration(12345) is None


def test_calibration_references_must_exist(store: Store) -> None:
    session = store.create_session("s").id
    with pytest.raises(MissingRecordError, match="session 40 does not exist"):
        store.add_calibration({}, [session], [40], parameter_set_id=None)
    with pytest.raises(MissingRecordError, match="parameter set 8 does not exist"):
        store.add_calibration({}, [session], [], parameter_set_id=8)
    with pytest.raises(InvalidRecordError, match="report cannot be stored as JSON"):
        store.add_calibration({"rank": float("inf")}, [session], [], parameter_set_id=None)
    with pytest.raises(InvalidRecordError, match=r"session_ids\[0\] must be an integer"):
        store.add_calibration({}, ["1"], [], parameter_set_id=None)  # type: ignore[list-item]
    assert store.calibrations() == []


def test_verifications(store: Store) -> None:
    sphere = store.create_session("sphere", kind="sphere", artefact={"diameter_mm": 25.4}).id
    spat = store.create_session("spat", kind="cone").id
    parameter_set = store.add_parameter_set(NOMINAL, "nominal").id
    first = store.add_verification(sphere, parameter_set, "sphere", {"form_mm": 0.011})
    second = store.add_verification(spat, None, "spat", {"max_radial_mm": 0.02})
    assert store.verification(first.id) == first
    assert (first.kind, first.result, first.parameter_set_id) == (
        "sphere",
        {"form_mm": 0.011},
        parameter_set,
    )
    assert store.verifications() == [first, second]
    assert store.verifications(session_id=spat) == [second]
    assert store.verifications(session_id=999) == []
    plan = store.add_verification(sphere, None, "plan", {"session_ids": [spat, 77]})
    assert store.verifications(session_id=spat) == [second, plan], "any of a plan's sessions"
    assert store.verifications(session_id=sphere) == [first], "a plan's list, not its first"
    assert store.verifications(after=first.id, limit=1) == [second]
    assert store.verifications(session_id=spat, after=second.id, limit=5) == [plan]
    assert store.verification(999) is None
    with pytest.raises(MissingRecordError, match="session 999 does not exist"):
        store.add_verification(999, None, "spat", {})
    with pytest.raises(MissingRecordError, match="parameter set 55 does not exist"):
        store.add_verification(spat, 55, "spat", {})
    with pytest.raises(InvalidRecordError, match="kind must not be empty"):
        store.add_verification(spat, None, "", {})


def test_probe_library(store: Store) -> None:
    assert store.active_probe() is None
    ball = store.add_probe("ball-6mm", [0.0, 0.0, 98.0], 6.0)
    point = store.add_probe("point", (0, 0, 110.5), 0)
    assert (ball.offset_mm, ball.ball_diameter_mm, ball.active) == ((0.0, 0.0, 98.0), 6.0, False)
    selected = store.set_active_probe("ball-6mm")
    assert selected is not None and selected.active
    updated = store.add_probe("ball-6mm", [0.1, -0.1, 98.02], 5.998)
    assert updated.id == ball.id and updated.active and updated.created == ball.created
    assert updated.offset_mm == (0.1, -0.1, 98.02)
    assert store.active_probe() == updated
    assert [p.name for p in store.probes()] == ["ball-6mm", "point"]
    store.set_active_probe("point")
    assert store.active_probe() == store.probe("point")
    assert store.probe("ball-6mm").active is False  # type: ignore[union-attr]
    assert store.set_active_probe("missing") is None
    assert store.probe("missing") is None
    assert store.active_probe().id == point.id  # type: ignore[union-attr]
    assert updated.to_dict()["offset_mm"] == [0.1, -0.1, 98.02]
    with pytest.raises(InvalidRecordError, match="must not be negative"):
        store.add_probe("bad", [0, 0, 0], -1.0)
    with pytest.raises(InvalidRecordError, match="offset_mm must have 3 values"):
        store.add_probe("bad", [0, 0], 1.0)
