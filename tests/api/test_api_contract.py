"""The OpenAPI schema states what the server enforces: schemathesis (every check, stateful
too, deterministic generation) finds nothing against a real daemon without a token. The
coverage phase (every boundary the schema states) runs here, once; the daemon with a token is
fuzzed in test_api_contract_token.py (a module of its own, so the two runs can take a core each).
"""

from __future__ import annotations

import pytest
from api_helpers import RunningDaemon
from contract_helpers import RUN_TIMEOUT_S, run_schemathesis


@pytest.mark.timeout(2 * RUN_TIMEOUT_S)
def test_schemathesis_finds_nothing_without_a_token(emulated: RunningDaemon) -> None:
    run_schemathesis(emulated, "coverage,fuzzing,stateful")
