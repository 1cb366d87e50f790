"""Makes the suite's shared helpers (waiting.py) importable from every test folder, and starts
the longest test files first.

`scripts/test` runs the suite on every core, a file per worker (pytest-xdist, --dist loadfile),
handing out the files in collection order: a long file collected last would leave one worker
busy with it while the others are done.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

LONGEST_FIRST = (
    "api/test_api_contract.py",
    "docs/test_readme.py",
    "console/test_console_calibration.py",
    "console/test_console_check.py",
    "api/test_api_contract_token.py",
    "api/test_api_restart_events.py",
    "api/test_api_verification_procedures.py",
    "emulator/test_emulator_cli.py",
)
"""The files that keep a worker longest (30 s to 2 min each on a busy 2-core machine, by
pytest --durations), longest first."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    def rank(item: pytest.Item) -> int:
        path = item.path.as_posix()
        ranks = (k for k, name in enumerate(LONGEST_FIRST) if path.endswith(name))
        return next(ranks, len(LONGEST_FIRST))

    items.sort(key=rank)  # stable: every file keeps its own order
