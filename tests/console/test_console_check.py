"""The guided SPAT in a real browser against a real daemon on the emulated arm: the page
leads through every articulation, and the figures it shows are the API's."""

from __future__ import annotations

import httpx
import pytest
from browser import Page
from shown import mm

MPE_MM = 0.020


def test_status_and_sessions_screens(page: Page, http: httpx.Client) -> None:
    page.open("#status")
    page.wait(lambda d: page.text("#st-state").startswith("connected"))
    page.wait(lambda d: page.text("#pt-x").endswith(" mm"))
    page.wait(lambda d: page.text("#st-rate").endswith(" Hz"))
    device = http.get("/v1/device").json()
    assert page.text("#st-firmware") == device["firmware"]
    assert page.text("#st-active") == str(device["active_parameter_set_id"])
    page.click("#emu-trigger")
    page.wait(lambda d: "Probe trigger" in page.text("#events"))
    page.screenshot("status")
    page.driver.set_window_size(800, 1280)  # a tablet, upright
    try:
        page.screenshot("status-tablet")
    finally:
        page.driver.set_window_size(1280, 800)

    page.click("#tab-sessions")
    page.fill("#ns-name", "browser session")
    page.choose("#ns-kind", "free")
    page.click("#ns-create")
    page.visible("#session-title")
    session_id = int(page.text("#session-title").split()[1].rstrip(":"))
    page.click("#capture-now")
    page.wait(lambda d: len(d.find_elements("css selector", "#points-table tbody tr")) == 1)
    for axis, value in zip("xyz", ("812.5", "-40.25", "377.125"), strict=True):
        page.fill(f"#capture-ref-{axis}", value)
    page.click("#capture-now")
    page.wait(lambda d: len(d.find_elements("css selector", "#points-table tbody tr")) == 2)
    points = http.get(f"/v1/sessions/{session_id}/points").json()["points"]
    assert points[0]["reference_mm"] is None
    assert points[1]["reference_mm"] == [812.5, -40.25, 377.125]
    first = page.find(f'#points-table tr[data-point-id="{points[0]["id"]}"]')
    assert mm(points[0]["x_mm"]) in first.text
    page.screenshot("sessions")
    first.find_element("css selector", "button").click()
    page.click("#confirm-ok")
    page.wait(lambda d: len(d.find_elements("css selector", "#points-table tbody tr")) == 1)
    remaining = http.get(f"/v1/sessions/{session_id}/points").json()["points"]
    assert [p["id"] for p in remaining] == [points[1]["id"]]
    page.click("#close-session")
    page.wait(lambda d: http.get(f"/v1/sessions/{session_id}").json()["closed"])


def test_the_screens_are_reached_with_the_keyboard(page: Page) -> None:
    from selenium.webdriver.common.keys import Keys

    page.open("#status")
    body = page.find("body")
    body.send_keys(Keys.TAB)  # the first stop is the first screen's tab
    for expected in ("tab-status", "tab-sessions", "tab-check"):
        page.wait(lambda d, e=expected: d.switch_to.active_element.get_attribute("id") == e)
        if expected != "tab-check":
            page.driver.switch_to.active_element.send_keys(Keys.TAB)
    page.driver.switch_to.active_element.send_keys(Keys.ENTER)
    page.visible("#check-start")
    assert page.find("#tab-check").get_attribute("aria-current") == "page"
    assert page.text('label[for="check-mpe-input"]') == "MPE (mm)"


def test_guided_spat_shows_the_api_figures_against_the_mpe(page: Page, http: httpx.Client) -> None:
    page.open("#check")
    page.choose("#check-test", "spat")
    page.fill("#check-mpe-input", str(MPE_MM))
    page.fill("#check-count", "8")
    page.click("#check-start")
    page.wait(lambda d: "Point 1 of 8" in page.text("#check-guide-step"))
    # The technician seats the probe and presses the arm's own button: the trigger reaches the
    # open session, and the page counts it from the stream.
    scenario = {"kind": "cone", "id": "cone-A", "position_mm": [700, 0, 0], "count": 8, "seed": 1}
    plan = http.post("/v1/emulator/scenario", json=scenario).json()
    assert http.post("/v1/emulator/pose", json={"q_deg": plan["poses"][0]["q_deg"]}).is_success
    assert http.post("/v1/emulator/trigger").is_success
    page.wait(lambda d: "Point 2 of 8" in page.text("#check-guide-step"))
    page.click("#check-guide-emulate-step")
    page.wait(lambda d: "Point 3 of 8" in page.text("#check-guide-step"))
    page.screenshot("field-check-guide")
    page.click("#check-guide-emulate-all")
    page.visible("#check-report")
    page.check()

    record = http.get("/v1/verifications").json()["verifications"][-1]
    result = record["result"]
    assert record["kind"] == "spat" and result["count"] == 8
    assert page.text("#check-id").startswith(f"{record['id']},")
    passes = []
    for axis in "xyz":
        half = result["half_range_mm"][axis]
        span = result["range_mm"][axis] if "range_mm" in result else 2 * half
        assert page.text(f"#fig-range-{axis}") == mm(span)
        assert page.text(f"#fig-half-{axis}") == mm(result["half_range_mm"][axis])
        assert page.text(f"#fig-2sigma-{axis}") == mm(result["two_sigma_mm"][axis])
        passes.append(span <= MPE_MM)
        assert page.text(f"#verdict-{axis}") == ("PASS" if passes[-1] else "FAIL")
    assert page.text("#fig-max-radial") == mm(result["max_radial_mm"])
    two_delta = result.get("two_delta_max_mm", 2 * result["max_radial_mm"])
    assert page.text("#fig-2dmax") == mm(two_delta)
    expected = result.get("pass", all(passes))
    assert page.text("#verdict-overall") == ("PASS" if expected else "FAIL")
    assert not expected, "the uncalibrated emulated arm is millimetres out: the SPAT must fail"
    assert page.text("#check-mpe") == mm(MPE_MM)
    page.screenshot("field-check-report", top="#check-report")
    page.screenshot("field-check-report-full", full_page=True)

    page.driver.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": "print"})
    try:  # the printed report: no tabs, no buttons, no setup form
        assert page.find("#check-report").is_displayed()
        assert not page.find("header.top").is_displayed()
        assert not page.find("#check-setup").is_displayed()
        assert not page.find("#check-print").is_displayed()
        page.screenshot("field-check-print", full_page=True)
    finally:
        page.driver.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": ""})


MAIN_FIGURES = {
    "sphere": {"#fig-p-size": "p_size_mm", "#fig-p-form": "p_form_mm"},
    "length": {"#fig-e-uni": "max_abs_error_mm", "#fig-error-range": "error_range_mm"},
    "location": {"#fig-l-dia": "l_dia_mm"},
}
JUDGED = {"sphere": ("p_size_mm", "p_form_mm"), "length": ("max_abs_error_mm",)}


@pytest.mark.parametrize("test", sorted(MAIN_FIGURES))
def test_guided_sphere_length_and_location_checks(
    page: Page, http: httpx.Client, test: str
) -> None:
    page.open("#check")
    page.choose("#check-test", test)
    page.fill("#check-mpe-input", str(MPE_MM))
    page.click("#check-start")
    page.visible("#check-guide-emulate-all")
    page.click("#check-guide-emulate-all")
    page.visible("#check-report")
    record = http.get("/v1/verifications").json()["verifications"][-1]
    assert record["kind"] == test
    result = record["result"]
    for css, key in MAIN_FIGURES[test].items():
        assert page.text(css) == mm(result[key])
    judged = JUDGED.get(test, ("l_dia_mm",))
    expected = result.get("pass", all(abs(result[key]) <= MPE_MM for key in judged))
    assert page.text("#verdict-overall") == ("PASS" if expected else "FAIL")
