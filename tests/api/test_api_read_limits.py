"""The read budget: reads within it run at once, over it they wait their slot, past the
longest wait they get 429; writes, /healthz and /metrics are never limited."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from api_helpers import RunningDaemon, clean_environment, problem, running_daemon

from aacmm_daemon.api.read_limits import ReadBudget


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_the_budget_paces_reads_to_its_rate_after_a_burst() -> None:
    clock = Clock()
    budget = ReadBudget(rate_hz=10.0, burst=3, clock=clock)
    assert [budget.reserve(1.0) for _ in range(3)] == [0.0, 0.0, 0.0]
    waits = [budget.reserve(1.0) for _ in range(3)]
    assert waits == pytest.approx([0.1, 0.2, 0.3])
    assert budget.reserve(0.35) is None  # would wait 0.4 s
    clock.now += 10.0  # idle for a while: the burst is available again, no more
    assert [budget.reserve(0.0) for _ in range(3)] == [0.0, 0.0, 0.0]
    assert budget.reserve(0.0) is None
    assert budget.delayed == 3 and budget.refused == 2


@pytest.fixture(scope="module")
def limited(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningDaemon]:
    with pytest.MonkeyPatch.context() as patch:
        clean_environment(patch)
        patch.setenv("AACMM_READ_RATE_LIMIT_HZ", "0.001")
        patch.setenv("AACMM_READ_BURST", "1")
        patch.setenv("AACMM_READ_MAX_WAIT_S", "0")
        with running_daemon(tmp_path_factory.mktemp("reads"), "--emulator") as running:
            yield running


def test_reads_over_the_budget_get_429_and_the_arm_paths_do_not(limited: RunningDaemon) -> None:
    with limited.client() as http:
        first = http.get("/v1/sessions")
        assert first.status_code == 200
        refused = http.get("/v1/sessions")
        assert problem(refused, 429)["type"].endswith(":too-many-reads")
        assert int(refused.headers["retry-after"]) >= 1
        session = http.post("/v1/sessions", json={"name": "writes are not limited"})
        assert session.status_code == 201
        assert http.post(f"/v1/sessions/{session.json()['id']}/points").status_code == 201
        assert http.post("/v1/emulator/trigger").status_code == 200
        for _ in range(3):
            assert http.get("/healthz").status_code == 200
        assert "aacmm_http_reads_refused_total 1.0" in http.get("/metrics").text
