"""Every list comes a page at a time with a `next` path; exports stream the whole session;
an artefact description has a size limit."""

from __future__ import annotations

from typing import Any

import httpx
from api_helpers import error_fields, problem

from aacmm_daemon.api import export_streams
from aacmm_daemon.store import MAX_ARTEFACT_BYTES


def _walk(http: httpx.Client, path: str, key: str) -> tuple[list[dict[str, Any]], int]:
    """Every item, following `next`; and how many pages that took."""
    items: list[dict[str, Any]] = []
    pages = 0
    url: str | None = path
    while url is not None:
        body = http.get(url).json()
        items += body[key]
        url = body["next"]
        pages += 1
        assert pages < 100
    return items, pages


def test_sessions_come_in_pages_that_cover_the_list_once(http: httpx.Client) -> None:
    made = [http.post("/v1/sessions", json={"name": f"paged {i}"}).json()["id"] for i in range(5)]
    everything = http.get("/v1/sessions", params={"limit": 1000}).json()
    assert everything["next"] is None
    items, pages = _walk(http, "/v1/sessions?limit=2", "sessions")
    assert [s["id"] for s in items] == [s["id"] for s in everything["sessions"]]
    assert pages == -(-len(items) // 2)
    after = http.get("/v1/sessions", params={"after": made[2], "limit": 2}).json()
    assert [s["id"] for s in after["sessions"]] == made[3:5]
    assert after["next"] is None or f"after={made[4]}" in after["next"]


def test_points_come_in_pages_and_exports_stream_the_whole_session(http: httpx.Client) -> None:
    session = http.post("/v1/sessions", json={"name": "points"}).json()["id"]
    for i in range(5):
        body = {"reference_mm": [float(i), 0.0, 0.0]}
        assert http.post(f"/v1/sessions/{session}/points", json=body).status_code == 201
    items, pages = _walk(http, f"/v1/sessions/{session}/points?limit=2", "points")
    assert len(items) == 5 and pages == 3
    assert [p["id"] for p in items] == sorted(p["id"] for p in items)
    recomputed, _ = _walk(http, f"/v1/sessions/{session}/points?limit=2&parameters=1", "points")
    assert {p["parameter_set_id"] for p in recomputed} == {1}
    csv = http.get(f"/v1/sessions/{session}/points", params={"format": "csv", "limit": 1})
    assert csv.headers["content-type"].startswith("text/csv")
    assert len(csv.text.splitlines()) == 1 + 5
    ply = http.get(f"/v1/sessions/{session}/points", params={"format": "ply"})
    assert "element vertex 5" in ply.text
    problem(http.get("/v1/sessions/999999/points", params={"format": "csv"}), 404)


def test_a_large_session_streams_across_store_pages(http: httpx.Client, monkeypatch: Any) -> None:
    monkeypatch.setattr(export_streams, "PAGE_POINTS", 2)
    session = http.post("/v1/sessions", json={"name": "pages"}).json()["id"]
    for i in range(5):
        body = {"reference_mm": [float(i), 1.0, 2.0]}
        assert http.post(f"/v1/sessions/{session}/points", json=body).status_code == 201
    rows = http.get(
        f"/v1/sessions/{session}/points", params={"format": "observations"}
    ).text.splitlines()
    assert [row.split(",")[6] for row in rows[1:]] == [repr(float(i)) for i in range(5)]


def test_page_bounds_are_validated(http: httpx.Client) -> None:
    for params in ({"limit": 0}, {"limit": 1001}, {"after": -1}, {"after": 2**63}):
        assert error_fields(http.get("/v1/sessions", params=params)), params
    for path in ("/v1/calibrations", "/v1/verifications", "/v1/parameters", "/v1/probes"):
        body = http.get(path, params={"limit": 1}).json()
        assert "next" in body, path


def test_probes_page_by_name(http: httpx.Client) -> None:
    for name in ("p-a", "p-b", "p-c"):
        body = {"name": name, "offset_mm": [0, 0, 100], "ball_diameter_mm": 6}
        assert http.post("/v1/probes", json=body).status_code in (200, 201)
    items, _ = _walk(http, "/v1/probes?limit=1", "probes")
    names = [p["name"] for p in items]
    assert names == sorted(names) and {"p-a", "p-b", "p-c"} <= set(names)


def test_an_oversized_artefact_is_refused(http: httpx.Client) -> None:
    artefact = {"note": "x" * (MAX_ARTEFACT_BYTES + 1)}
    response = http.post("/v1/sessions", json={"name": "big", "artefact": artefact})
    assert "artefact" in problem(response, 422)["detail"]
