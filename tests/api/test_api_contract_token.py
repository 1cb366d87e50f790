"""The OpenAPI schema holds on a daemon with an API token too: schemathesis finds nothing with
the token given, and nothing without it (every write then a 401 the schema states)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from api_helpers import TOKEN, RunningDaemon, clean_environment, running_daemon
from contract_helpers import RUN_TIMEOUT_S, run_schemathesis


@pytest.fixture(scope="module")
def guarded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningDaemon]:
    with pytest.MonkeyPatch.context() as patch:
        clean_environment(patch)
        patch.setenv("AACMM_API_TOKEN", TOKEN)
        with running_daemon(tmp_path_factory.mktemp("contract"), "--emulator") as running:
            yield running


@pytest.mark.timeout(2 * RUN_TIMEOUT_S)
def test_schemathesis_finds_nothing_with_a_token_given_or_not(guarded: RunningDaemon) -> None:
    run_schemathesis(guarded, "fuzzing,stateful", "--header", f"Authorization: Bearer {TOKEN}")
    run_schemathesis(guarded, "fuzzing,stateful")
