"""The console's pure rendering and message handling, run in the browser on hand-made inputs:
report fields that a newer daemon adds (warnings, per-point residuals with outliers, predicted
error, the daemon's own verdict and range), and stream messages sent one by one or in batches."""

from __future__ import annotations

from typing import Any

from browser import Page

from aacmm_daemon.console import ConsoleAssets

RENDER = """
const [base, kind, input, done] = arguments;
Promise.all([import(`/${base}/js/report.js`), import(`/${base}/js/figures.js`),
             import(`/${base}/js/stream.js`)])
  .then(([report, figures, stream]) => {
    const box = document.createElement("div");
    box.id = "scratch";
    document.body.append(box);
    if (kind === "report") {
      box.append(...report.calibrationReport(input, null).flat());
      done(box.innerText);
    } else if (kind === "figures") {
      const shown = figures.figures(input.result, input.mpe);
      box.append(...shown.body);
      done({pass: shown.pass, source: shown.source, notes: shown.notes, text: box.innerText});
    } else {
      const seen = [];
      stream.on("point", (p) => seen.push(`point ${p.seq}`));
      stream.on("trigger", (t) => seen.push(`trigger ${t.event_id}`));
      input.forEach((message) => stream.dispatch(message));
      done(seen);
    }
    box.remove();
  })
  .catch((error) => done(`error: ${error}`));
"""

AXIS = {"max_mm": 0.5, "std_mm": 0.1, "mean_abs_mm": 0.2, "rms_mm": 0.3}
STATS = {axis: AXIS for axis in ("x", "y", "z", "distance")}


def run(page: Page, kind: str, value: Any) -> Any:
    page.open()
    result = page.driver.execute_async_script(RENDER, ConsoleAssets().base, kind, value)
    assert not (isinstance(result, str) and result.startswith("error")), result
    return result


def test_a_report_with_warnings_outliers_and_predicted_error(page: Page) -> None:
    report = {
        "id": 7, "parameter_set_id": 9, "nominal_parameter_set_id": 1, "session_ids": [1, 2],
        "validation_session_ids": [], "rank": 23, "parameter_count": 23, "fixed": [],
        "residual_sigma_mm": 0.004, "dependencies": [], "table": [],
        "residuals": {"before": STATS, "after": STATS, "poses": 3},
        "predicted_error_mm": {"rms": 0.0123, "max": 0.0456},
        "covariance": {
            "parameters": ["a1", "d2", "theta3"],
            "matrix_mm_deg": [[4.0, 1.0, 3.8], [1.0, 1.0, 0.0], [3.8, 0.0, 4.0]],
        },
        "warnings": [{"code": "weak_identifiability", "message": "add poses with joint 5 turned"}],
        "points": [
            {"index": 0, "session_id": 1, "point_id": 11, "residual_mm": [0.001, 0, 0],
             "weight": 1, "outlier": False},
            {"index": 1, "session_id": 1, "point_id": 12, "residual_mm": [0.3, 0.4, 0],
             "weight": 0, "outlier": True},
        ],
    }  # fmt: skip
    text = run(page, "report", report)
    assert "weak identifiability: add poses with joint 5 turned" in text
    assert "rms 0.0123 mm, max 0.0456 mm" in text
    assert "Outliers (✕): point 12 of session 1." in text
    assert "a1–theta3 0.950, a1–d2 0.500, d2–theta3 0.000." in text


def test_the_daemons_verdict_and_range_win_over_the_consoles(page: Page) -> None:
    result = {
        "test": "spat", "standard": "ASME", "count": 5,
        "half_range_mm": {"x": 0.01, "y": 0.01, "z": 0.01},
        "range_mm": {"x": 0.0201, "y": 0.02, "z": 0.02},
        "two_sigma_mm": {"x": 0.01, "y": 0.01, "z": 0.01},
        "max_radial_mm": 0.01, "two_delta_max_mm": 0.0202, "two_sigma_radial_mm": 0.01,
        "max_span_mm": 0.02, "mpe_mm": 0.03, "pass": True,
    }  # fmt: skip
    shown = run(page, "figures", {"result": result, "mpe": None})
    assert shown["pass"] is True and shown["source"].startswith("Verdict by the daemon")
    assert shown["notes"] == [] and "0.0201 mm" in shown["text"] and "0.0202 mm" in shown["text"]
    del result["range_mm"], result["two_delta_max_mm"], result["pass"], result["mpe_mm"]
    shown = run(page, "figures", {"result": result, "mpe": 0.015})
    assert shown["pass"] is False and shown["source"].startswith("Verdict by the console")
    assert len(shown["notes"]) == 2 and "0.0200 mm" in shown["text"]


def test_stream_messages_one_by_one_and_in_batches(page: Page) -> None:
    point = {"type": "point", "x_mm": 1, "y_mm": 2, "z_mm": 3, "q_deg": [0] * 6}
    messages = [
        {**point, "seq": 1},
        [{**point, "seq": 2}, {**point, "seq": 3}],
        {"type": "points", "points": [{**point, "seq": 4}]},
        {"type": "trigger", "event_id": 5, **{k: v for k, v in point.items() if k != "type"}},
    ]
    seen = run(page, "stream", messages)
    assert seen == ["point 1", "point 2", "point 3", "point 4", "trigger 5"]
