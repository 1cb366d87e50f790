"""The guided on-site calibration in a real browser against a real daemon on the emulated arm:
four cones and two bar placements touched through the page, the report's figures equal to the
API's, activation with confirmation, then a roll back from the history."""

from __future__ import annotations

import httpx
import numpy as np
from api_helpers import move_to, truth
from browser import Page
from shown import mm, number

AXES = ("x", "y", "z", "distance")


def quantity(value: float, unit: str) -> str:
    text = number(value, 6)
    return f"{text}°" if unit == "deg" else f"{text} mm"


def history_row(page: Page, parameter_set_id: int) -> str:
    return page.text(f'#param-history-table tr[data-set="{parameter_set_id}"]')


def test_guided_onsite_calibration_activate_and_roll_back(page: Page, http: httpx.Client) -> None:
    nominal_id = http.get("/v1/parameters/active").json()["id"]
    page.open("#calibration")
    page.choose("#calib-procedure", "artefact")
    page.fill("#calib-articulations", "10")
    page.fill("#calib-touches", "4")
    page.click("#calib-start")
    page.wait(lambda d: "Articulation 1 of 10" in page.text("#calib-guide-step"))
    assert "cone A" in page.text("#calib-guide-step")
    page.screenshot("calibration-guide")
    # One pose at a time through the cones until the guide asks for the bar's first end, a
    # state that stays until the next click: with "all remaining poses" it can come and go
    # between two looks at the page, and waiting for it then timed out now and then.
    for _ in range(100):
        shown = page.wait(lambda d: page.text("#calib-guide-step"))
        if "FIRST end" in shown:
            break
        page.click("#calib-guide-emulate-step")
        page.wait(lambda d, before=shown: page.text("#calib-guide-step") != before)
    else:
        raise AssertionError(f"the guide never asked for the bar; it shows {shown!r}")
    page.screenshot("calibration-guide-bar")
    page.click("#calib-guide-emulate-all")
    page.visible("#calib-report")
    page.check()

    report = http.get("/v1/calibrations").json()["calibrations"][-1]
    assert len(report["session_ids"]) == 6
    assert page.text("#calib-candidate") == str(report["parameter_set_id"])
    assert page.text("#calib-rank").startswith(f"{report['rank']} of {report['parameter_count']}")
    for when in ("before", "after"):
        for axis in AXES:
            figures = report["residuals"][when][axis]
            assert page.text(f"#res-{when}-rms-{axis}") == mm(figures["rms_mm"])
            assert page.text(f"#res-{when}-max-{axis}") == mm(figures["max_mm"])
    assert report["residuals"]["after"]["distance"]["rms_mm"] < 1e-3
    for row in report["table"]:
        assert page.text(f"#param-change-{row['name']}") == quantity(row["change"], row["unit"])
        if row["uncertainty"] is not None:
            assert page.text(f"#param-unc-{row['name']}") == "± " + quantity(
                row["uncertainty"], row["unit"]
            )
    page.screenshot("calibration-report", top=".residuals")
    page.screenshot("calibration-report-full", full_page=True)

    page.click("#calib-activate")
    page.visible("#confirm-ok")
    page.click("#confirm-ok")
    page.wait(lambda d: page.text("#calib-activate") == "This set is active")
    assert http.get("/v1/parameters/active").json()["id"] == report["parameter_set_id"]
    page.wait(lambda d: "● active" in history_row(page, report["parameter_set_id"]))

    page.click("#tab-check")  # the field check after the calibration passes
    page.choose("#check-test", "spat")
    page.fill("#check-mpe-input", "0.020")
    page.click("#check-start")
    page.click("#check-guide-emulate-all")
    page.visible("#check-report")
    spat = http.get("/v1/verifications").json()["verifications"][-1]
    assert spat["parameter_set_id"] == report["parameter_set_id"]
    assert page.text("#verdict-overall") == "PASS"
    assert page.text("#fig-max-radial") == mm(spat["result"]["max_radial_mm"])
    page.screenshot("field-check-after-calibration", top="#check-report")

    page.click("#tab-calibration")

    page.click(f"#param-activate-{nominal_id}")
    page.click("#confirm-ok")
    page.wait(lambda d: "● active" in history_row(page, nominal_id))
    assert http.get("/v1/parameters/active").json()["id"] == nominal_id


def test_guided_reference_point_calibration(page: Page, http: httpx.Client) -> None:
    page.open("#calibration")
    page.choose("#calib-procedure", "reference")
    page.fill("#calib-poses", "20")
    page.fill("#calib-validation", "8")
    page.click("#calib-start")
    page.wait(lambda d: "Pose 1 of 20" in page.text("#calib-guide-step"))
    assert page.find("#calib-guide-ref-x").is_displayed()
    # The calibration poses follow the daemon's pose guidance: the page shows its first pose.
    fit_session = int(page.text("#calib-guide .stage").rsplit("session ", 1)[1])
    guidance = http.get(f"/v1/sessions/{fit_session}/guidance", params={"count": 1}).json()
    first = guidance["suggestions"][0]["q_deg"]
    shown = [float(part[:-1]) for part in page.text("#calib-guide-suggested-q").split()[1::2]]
    assert np.allclose(shown, first, atol=0.051)
    assert mm(guidance["suggestions"][0]["predicted_error_mm"]["rms"]) in page.text(
        "#calib-guide-suggested-error"
    )
    # How far the live arm (from the stream) still has to turn, joint by joint.
    page.wait(lambda d: "Still to turn: J1 " in page.text("#calib-guide-suggested-offset"))
    assert len(page.text("#calib-guide-suggested-offset").split("°")) == 7
    page.click("#calib-guide-emulate-all")
    page.visible("#calib-report")
    page.check()

    report = http.get("/v1/calibrations").json()["calibrations"][-1]
    assert report["validation_session_ids"] and report["validation"]["poses"] == 8
    for when in ("before", "after"):
        for axis in AXES:
            figures = report["validation"][when][axis]
            assert page.text(f"#val-{when}-rms-{axis}") == mm(figures["rms_mm"])
    assert report["validation"]["after"]["distance"]["rms_mm"] < 2e-3
    assert report["session_id"] == fit_session
    references = http.get(f"/v1/sessions/{report['session_id']}/points").json()["points"]
    assert len(references) == 20 and all(p["reference_mm"] for p in references)
    turned = (np.array(references[0]["q_deg"]) - first + 180.0) % 360.0 - 180.0
    assert np.abs(turned).max() < 1e-3  # the emulated arm went to the suggested pose
    if "points" not in report:  # the console works the reference residuals out itself
        bars = page.driver.find_elements("css selector", "#calib-points svg rect.bar")
        assert len(bars) == 20
        assert "Computed by the console" in page.text("#calib-points")


def reference_session(http: httpx.Client, name: str, seed: int, count: int, noise_mm: float) -> int:
    """A reference session recorded over HTTP (the setup, not the subject, of the test)."""
    session_id = http.post("/v1/sessions", json={"name": name, "kind": "reference"}).json()["id"]
    rng = np.random.default_rng(seed)
    for q in rng.uniform(-150.0, 150.0, size=(count, 6)).tolist():
        move_to(http, q)
        reference = [t + rng.normal(0.0, noise_mm) for t in truth(http)]
        captured = http.post(f"/v1/sessions/{session_id}/points", json={"reference_mm": reference})
        assert captured.status_code == 201, captured.text
    return session_id


def test_a_worse_set_is_activated_only_after_a_second_confirmation(
    page: Page, http: httpx.Client
) -> None:
    validation = reference_session(http, "validation", 7, 12, 0.0)
    good = reference_session(http, "good references", 8, 30, 0.0)
    body = {"session_id": good, "validation_session_id": validation}
    good_report = http.post("/v1/calibrations", json=body).json()
    assert http.post(f"/v1/calibrations/{good_report['id']}/activate").status_code == 200
    noisy = reference_session(http, "noisy references", 9, 30, 0.3)
    body = {"session_id": noisy, "validation_session_id": validation}
    worse = http.post("/v1/calibrations", json=body).json()

    page.expected_statuses.add(409)  # the refusal is the subject: Chromium logs it
    page.open("#calibration")
    page.click(f'button[aria-label="Show calibration {worse["id"]}"]')
    page.click("#calib-activate")
    page.click("#confirm-ok")
    page.wait(lambda d: "Activate it anyway?" in page.text("#confirm-text"))
    assert "candidate rms" in page.text("#confirm-text")
    page.click("#confirm-cancel")
    page.visible("#calib-activate")
    assert http.get("/v1/parameters/active").json()["id"] == good_report["parameter_set_id"]

    page.click("#calib-activate")
    page.click("#confirm-ok")
    page.wait(lambda d: "Activate it anyway?" in page.text("#confirm-text"))
    page.click("#confirm-ok")
    page.wait(lambda d: page.text("#calib-activate") == "This set is active")
    assert http.get("/v1/parameters/active").json()["id"] == worse["parameter_set_id"]
    page.click(f"#param-activate-{good_report['parameter_set_id']}")
    page.click("#confirm-ok")
    page.wait(lambda d: "● active" in history_row(page, good_report["parameter_set_id"]))


def test_the_arms_joint_ranges_are_stated_from_the_page(page: Page, http: httpx.Client) -> None:
    """The card shows the active set's ranges; saving new ones makes a new active set with them,
    and pose guidance keeps to them from then on."""
    before = http.get("/v1/parameters/active").json()
    stops = [[-180, 180], [-120, 60], [-180, 180], [-30, 150], [-180, 180], [-110, 110]]
    page.open("#calibration")
    page.wait(lambda d: f"parameter set {before['id']}" in page.text("#ranges-note"))
    stated = before["parameters"].get("joint_ranges_deg") or [[-180, 180]] * 6
    for joint, (low, high) in enumerate(stated, start=1):
        assert float(page.find(f"#ranges-{joint}-from").get_attribute("value")) == low
        assert float(page.find(f"#ranges-{joint}-to").get_attribute("value")) == high
    try:
        for joint, (low, high) in enumerate(stops, start=1):
            page.fill(f"#ranges-{joint}-from", str(low))
            page.fill(f"#ranges-{joint}-to", str(high))
        page.click("#ranges-save")
        page.visible("#confirm-ok")
        page.click("#confirm-ok")
        page.wait(lambda d: http.get("/v1/parameters/active").json()["id"] != before["id"])
        active = http.get("/v1/parameters/active").json()
        assert active["parameters"]["joint_ranges_deg"] == stops
        assert active["parameters"]["joints"] == before["parameters"]["joints"]
        page.wait(
            lambda d: f"active parameter set {active['id']} states" in page.text("#ranges-note")
        )
        page.wait(lambda d: "● active" in history_row(page, active["id"]))
        session = http.post("/v1/sessions", json={"name": "within the stated ranges"}).json()["id"]
        found = http.get(f"/v1/sessions/{session}/guidance", params={"count": 10}).json()
        low, high = np.array(stops, dtype=float).T
        poses = np.array([s["q_deg"] for s in found["suggestions"]])
        assert np.all((poses >= low) & (poses <= high))
        page.check()
    finally:
        http.post(f"/v1/parameters/{before['id']}/activate")
