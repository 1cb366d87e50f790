"""A real headless Chromium (Debian's) over WebDriver, watched for console errors and for any
request to a host other than the daemon.

Chromium writes every console message to the `browser` log and every network event to the
`performance` log; `Page.check()` reads both after each step and fails the test on a console
error or a request that leaves the daemon's origin.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
WAIT_S = 60.0
"""Generous: two busy cores, and a whole procedure may sit behind one wait."""
LOCAL_SCHEMES = {"data", "blob", "about", "chrome", "devtools"}
DEFAULT_SCREENSHOTS = Path(__file__).resolve().parents[2] / "build" / "screenshots"
SCREENSHOTS = Path(os.environ.get("AACMM_SCREENSHOT_DIR", DEFAULT_SCREENSHOTS))


def _missing() -> str | None:
    for path in (CHROMIUM, CHROMEDRIVER):
        if not Path(path).exists():
            return f"{path} is not installed (apt-get install chromium chromium-driver)"
    return None


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    """One Chromium per test module, at 1280×800, with console and network logs."""
    reason = _missing()
    if reason:
        pytest.skip(reason)
    os.environ["SE_OFFLINE"] = "true"  # Selenium Manager must never try to download a driver
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="aacmm-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        "--window-size=1280,800",
        f"--user-data-dir={profile}",
    ):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=options)
    driver.set_script_timeout(WAIT_S)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


@dataclass
class Page:
    driver: Any
    base_url: str
    requests: list[str] = field(default_factory=list)
    console: list[dict[str, Any]] = field(default_factory=list)
    expected_statuses: set[int] = field(default_factory=set)
    """HTTP statuses a test provokes on purpose; Chromium logs each as a network error."""

    def open(self, fragment: str = "") -> None:
        """A fresh page: a change of fragment alone would keep the old document."""
        self.driver.get("about:blank")
        self.driver.get(f"{self.base_url}/{fragment}")
        self.wait(lambda d: d.execute_script("return document.body.dataset.ready") == "true")
        self.check()

    def wait(self, condition: Callable[[Any], Any], timeout: float = WAIT_S) -> Any:
        from selenium.common.exceptions import StaleElementReferenceException, TimeoutException
        from selenium.webdriver.support.ui import WebDriverWait

        # The page re-renders its guide after every point: an element found a moment ago
        # may be gone by the time it is read, which means "not yet", not a failure.
        wait = WebDriverWait(
            self.driver,
            timeout,
            poll_frequency=0.05,
            ignored_exceptions=(StaleElementReferenceException,),
        )
        try:
            return wait.until(condition)
        except TimeoutException:
            shown = self.driver.execute_script("return document.body.innerText")
            raise AssertionError(
                f"the page did not get there in {timeout:g} s; it shows:\n{str(shown)[-3000:]}"
            ) from None

    def find(self, css: str) -> Any:
        from selenium.webdriver.common.by import By

        return self.driver.find_element(By.CSS_SELECTOR, css)

    def visible(self, css: str) -> Any:
        from selenium.webdriver.common.by import By
        from selenium.webdriver.support import expected_conditions as ec

        return self.wait(ec.visibility_of_element_located((By.CSS_SELECTOR, css)))

    def click(self, css: str) -> None:
        from selenium.webdriver.common.by import By
        from selenium.webdriver.support import expected_conditions as ec

        self.wait(ec.element_to_be_clickable((By.CSS_SELECTOR, css))).click()

    def text(self, css: str) -> str:
        return self.find(css).text

    def fill(self, css: str, value: str) -> None:
        element = self.find(css)
        element.clear()
        element.send_keys(value)

    def choose(self, css: str, value: str) -> None:
        from selenium.webdriver.support.ui import Select

        Select(self.find(css)).select_by_value(value)

    def check(self) -> None:
        """Fail on any console error so far, or any request that left the daemon's origin."""
        own = urlsplit(self.base_url).netloc
        for entry in self.driver.get_log("performance"):
            message = json.loads(entry["message"])["message"]
            params = message.get("params", {})
            if message["method"] == "Network.requestWillBeSent":
                url = params["request"]["url"]
            elif message["method"] == "Network.webSocketCreated":
                url = params["url"]
            else:
                continue
            self.requests.append(url)
            parts = urlsplit(url)
            if parts.scheme not in LOCAL_SCHEMES:
                assert parts.netloc == own, f"the console requested another host: {url}"
        for entry in self.driver.get_log("browser"):
            self.console.append(entry)
            if entry["level"] in ("SEVERE", "ERROR"):
                assert self._expected(entry), f"console error: {entry}"

    def _expected(self, entry: dict[str, Any]) -> bool:
        return entry.get("source") == "network" and any(
            f"status of {status} " in entry["message"] for status in self.expected_statuses
        )

    def screenshot(self, name: str, full_page: bool = False, top: str | None = None) -> Path:
        """A PNG of the viewport (scrolled so that `top` starts it), or of the whole page."""
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        path = SCREENSHOTS / f"{name}.png"
        self.driver.execute_script("document.getElementById('toast').hidden = true")  # transient
        if full_page:
            shot = self.driver.execute_cdp_cmd(
                "Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True}
            )
            path.write_bytes(base64.b64decode(shot["data"]))
        else:
            if top is None:
                self.driver.execute_script("window.scrollTo(0, 0)")
            else:
                self.driver.execute_script("arguments[0].scrollIntoView()", self.find(top))
            self.driver.save_screenshot(str(path))
        return path


@pytest.fixture
def page(browser: Any, emulated: Any) -> Iterator[Page]:
    """The console of the module's daemon in the module's browser; checked after the test."""
    view = Page(browser, emulated.base_url)
    yield view
    view.check()
