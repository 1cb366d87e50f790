"""A daemon with an API token: the console asks for it once, keeps it for the tab only, sends
it on writes and never in a URL; a wrong token is asked for again."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest
from api_helpers import TOKEN, clean_environment
from browser import Page


@pytest.fixture(scope="module")
def module_environment() -> Iterator[None]:
    with pytest.MonkeyPatch.context() as patch:
        clean_environment(patch)
        patch.setenv("AACMM_API_TOKEN", TOKEN)
        yield


def test_the_token_is_asked_for_kept_in_the_tab_and_never_in_a_url(
    page: Page, http: httpx.Client
) -> None:
    page.driver.get(page.base_url + "/")
    page.visible("#token-input")
    page.find("#token-input").send_keys(TOKEN + "-wrong")
    page.click("#token-save")
    page.wait(lambda d: d.execute_script("return document.body.dataset.ready") == "true")

    page.expected_statuses.add(403)
    page.open("#sessions")
    page.fill("#ns-name", "with a token")
    page.click("#ns-create")
    page.visible("#token-input")
    assert "not this daemon's" in page.text("#token-reason")
    page.find("#token-input").send_keys(TOKEN)
    page.click("#token-save")
    page.visible("#session-title")
    page.check()
    sessions = http.get("/v1/sessions").json()["sessions"]
    assert [s["name"] for s in sessions] == ["with a token"]

    stored = page.driver.execute_script("return sessionStorage.getItem('aacmm-daemon.token')")
    assert stored == TOKEN
    assert page.driver.execute_script("return localStorage.length") == 0
    assert page.requests and not any(TOKEN in url for url in page.requests)
    assert page.text("#token-button") == "Forget API token"
    page.click("#token-button")
    assert page.driver.execute_script("return sessionStorage.length") == 0
