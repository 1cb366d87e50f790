"""The documentation tests: the README harness and the API test fixtures are importable."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "api"))

from daemon_fixtures import emulated, emulator_options, http, module_environment

__all__ = ["emulated", "emulator_options", "http", "module_environment"]
