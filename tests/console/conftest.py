"""Fixtures of the console tests: a real emulator-mode daemon (the tests/api fixtures) and a
real headless Chromium driven over WebDriver."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "api"))

from browser import browser, page
from daemon_fixtures import emulated, emulator_options, http, module_environment

__all__ = ["browser", "emulated", "emulator_options", "http", "module_environment", "page"]
