"""`GET /` and the console's files: content types, a strict CSP, caching, nothing external."""

from __future__ import annotations

import re

import httpx

from aacmm_daemon.console import ConsoleAssets


def test_page_names_only_its_own_hashed_assets(http: httpx.Client) -> None:
    response = http.get("/")
    assert response.status_code == 200
    assert response.headers["content-type"] == "text/html; charset=utf-8"
    csp = response.headers["content-security-policy"]
    assert "default-src 'self'" in csp and "script-src 'self'" in csp
    assert "unsafe-inline" not in csp and "unsafe-eval" not in csp
    assert response.headers["cache-control"] == "no-cache"
    assert response.headers["x-content-type-options"] == "nosniff"
    assets = ConsoleAssets()
    links = [
        link
        for link in re.findall(r'(?:href|src)="([^"]+)"', response.text)
        if not link.startswith("#") and link != "/docs"
    ]
    assert len(links) == 3 and all(link.startswith(f"{assets.base}/") for link in links), links
    assert "<script>" not in response.text and " style=" not in response.text


def test_assets_are_cached_for_good_and_revalidated(http: httpx.Client) -> None:
    assets = ConsoleAssets()
    types = {"js/app.js": "text/javascript", "console.css": "text/css", "icon.svg": "image/svg+xml"}
    for name, kind in types.items():
        response = http.get(f"/{assets.base}/{name}")
        assert response.status_code == 200, name
        assert response.headers["content-type"].startswith(kind)
        assert "immutable" in response.headers["cache-control"]
        tag = {"If-None-Match": response.headers["etag"]}
        again = http.get(f"/{assets.base}/{name}", headers=tag)
        assert again.status_code == 304 and not again.content
    page = http.get("/")
    assert http.get("/", headers={"If-None-Match": page.headers["etag"]}).status_code == 304


def test_unknown_files_and_old_builds_are_problems(http: httpx.Client) -> None:
    assets = ConsoleAssets()
    for path in (
        f"/{assets.base}/nope.js",
        "/console/000000000000/js/app.js",
        f"/{assets.base}/js/%2e%2e/console.css",
    ):
        response = http.get(path)
        assert response.status_code == 404, path
        assert response.headers["content-type"] == "application/problem+json"


def test_no_script_names_another_host() -> None:
    assets = ConsoleAssets()
    for name in assets.names():
        body = assets.asset(assets.digest, name).body.decode()
        hosts = re.findall(r"https?://[^\s\"'`)]+", body)
        assert all("www.w3.org/2000/svg" in host for host in hosts), (name, hosts)
