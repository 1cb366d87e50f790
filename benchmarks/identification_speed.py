"""identify() against two scipy least_squares baselines and the calibration service, one run.

Baselines, same data, same run:
- `2-point`: what users of general robotics toolkits do: all 25 parameters (mm and degrees) to
  scipy.optimize.least_squares with jac="2-point" and the residual of a batched forward model
  (ours, so the comparison is of the method, not of the forward kinematics);
- `LM`: scipy's MINPACK Levenberg-Marquardt (method="lm") on the same 23 identifiable
  parameters, given our analytic Jacobian and forward model: the solver alone, no report.
identify() includes everything its report needs (robust check, full covariance, predicted
workspace error, variance components, warnings). `service` is the 2,000-point calibration as
POST /v1/calibrations runs it in its worker thread (CalibrationService.run on a real SQLite
store: load the points, identify, store the set and the report), reported against identify()
alone, the time to write its response body (as the route does, against FastAPI's
validation through the response model), its commit and reading the stored report back.
Figures: best-of-k wall time (interleaved), the ratios, the validation error each reaches, and
peak traced memory (tracemalloc, in separate runs so it does not slow the timed ones).

    python benchmarks/identification_speed.py
"""

from __future__ import annotations

import itertools
import os
import sys
import tempfile
import timeit
import tracemalloc
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np
from fastapi.responses import JSONResponse
from scipy.optimize import least_squares

from aacmm_daemon.api.models.calibrations import CalibrationReport, report_payload
from aacmm_daemon.api.routes.calibrations import report_response
from aacmm_daemon.driver import CompensationModel
from aacmm_daemon.kinematics import (
    PAPER_PARAMETERS,
    ForwardModel,
    ParameterSet,
    identify,
    paper_truth,
    probe_points,
)
from aacmm_daemon.kinematics.jacobian import (
    INDEX,
    PARAMETER_COUNT,
    from_internal,
    internal_vector,
    point_jacobian,
)
from aacmm_daemon.services.calibration import CalibrationService
from aacmm_daemon.services.parameters import ParameterService
from aacmm_daemon.store import CalibrationRecord, Store

SIZES = (50, 2_000, 10_000)
SERVICE_POSES = 2_000
SERVICE_REPEATS = 21
"""Pairs of (service, identify) runs, about 20 ms each: on a machine shared with other work the
service (a commit's fsync, a read of 2,000 points) varies more than identify() alone, and a
best-of-9 still differed by 1.4x from run to run."""
IDENTIFIABLE = tuple(n for n in PAPER_PARAMETERS if n not in ("theta6", "alpha6"))
"""The paper's 25 minus the structurally dependent pair identify() fixes on this arm."""


def baseline(nominal: ParameterSet, q_deg: np.ndarray, reference: np.ndarray) -> ParameterSet:
    """All 25 parameters, finite differences, scipy's default trust-region reflective method."""
    q_rad = np.radians(q_deg)

    def residuals(x: np.ndarray) -> np.ndarray:
        model = ForwardModel(nominal.with_values(dict(zip(PAPER_PARAMETERS, x, strict=True))))
        return (model.points_rad(q_rad) - reference).reshape(-1)

    fit = least_squares(residuals, nominal.values(PAPER_PARAMETERS), jac="2-point")
    return nominal.with_values(dict(zip(PAPER_PARAMETERS, fit.x, strict=True)))


def lm_analytic(nominal: ParameterSet, q_deg: np.ndarray, reference: np.ndarray) -> ParameterSet:
    """MINPACK LM on the identifiable parameters, with our analytic Jacobian."""
    kept = [INDEX[n] for n in IDENTIFIABLE]
    q_rad, start = np.radians(q_deg), internal_vector(nominal)
    target = np.ascontiguousarray(reference.T).reshape(-1)

    def vector(x: np.ndarray) -> np.ndarray:
        v = start.copy()
        v[kept] = x
        return v

    def residuals(x: np.ndarray) -> np.ndarray:
        points = ForwardModel(from_internal(nominal, vector(x))).points_rad(q_rad)
        return np.ascontiguousarray(points.T).reshape(-1) - target

    def jacobian(x: np.ndarray) -> np.ndarray:
        _, jac = point_jacobian(vector(x), q_rad)
        return jac.reshape(PARAMETER_COUNT, -1).T[:, kept]

    fit = least_squares(residuals, start[kept], jac=jacobian, method="lm")
    return from_internal(nominal, vector(fit.x))


def service_run(
    nominal: ParameterSet, q_deg: np.ndarray, reference: np.ndarray
) -> tuple[Callable[[], CalibrationRecord], Store]:
    """A calibration as the POST runs it, on a real store holding the points; and the store."""
    folder = Path(tempfile.mkdtemp(prefix="aacmm-bench-"))
    store = Store(folder / "bench.sqlite3")
    parameters = ParameterService(store, CompensationModel(parameters=nominal))
    parameters.ensure_active(nominal)
    session = store.create_session("bench", kind="reference")
    records = [
        {
            "source": "manual",
            "seq": k,
            "counts": [0] * 6,
            "q_deg": q.tolist(),
            "device_time_us": k,
            "host_time": 0.0,
            "x_mm": 0.0,
            "y_mm": 0.0,
            "z_mm": 0.0,
            "parameter_set_id": 1,
            "reference_mm": r.tolist(),
        }
        for k, (q, r) in enumerate(zip(q_deg, reference, strict=True))
    ]
    store.add_points_many(session.id, records)
    service = CalibrationService(store, parameters)
    return lambda: service.run([session.id]), store


def response_bodies(record: object, repeats: int) -> tuple[float, float]:
    """Best-of ms of the POST's response body: through the response model (what FastAPI does
    with a returned dict) and as the route writes it, interleaved."""

    def validated() -> object:
        payload = CalibrationReport.model_validate(report_payload(record)).model_dump(mode="json")
        return JSONResponse(payload)

    pairs = [
        (
            timeit.timeit(validated, number=1),
            timeit.timeit(lambda: report_response(record), number=1),
        )
        for _ in range(repeats)
    ]
    return tuple(min(column) * 1e3 for column in zip(*pairs, strict=True))  # type: ignore[return-value]


def peak_mib(task: Callable[[], object]) -> float:
    tracemalloc.start()
    task()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def main() -> None:
    nominal, truth = ParameterSet.nominal(), paper_truth()
    rng = np.random.default_rng(2)
    q_val = 180.0 - rng.uniform(0.0, 360.0, (1_000, 6))
    ref_val = probe_points(truth, q_val)
    print(
        f"{'poses':>7} {'identify ms':>12} {'LM ms':>8} {'ratio':>6} {'2-point ms':>11} "
        f"{'ratio':>7} {'identify val. max mm':>21} {'LM val. max mm':>15} "
        f"{'2-point val. max mm':>20} {'identify MiB':>13} {'2-point MiB':>12}"
    )
    for n in SIZES:
        q = 180.0 - rng.uniform(0.0, 360.0, (n, 6))
        ref = probe_points(truth, q)
        # Enough for a steady best-of on a shared machine (best-of-5 swung the 2,000-pose ratio
        # by a fifth from run to run).
        repeats = 24 if n <= 50 else 18 if n <= 2_000 else 6

        def ours(q: np.ndarray = q, ref: np.ndarray = ref) -> ParameterSet:
            return identify(nominal, q, ref).parameters

        def theirs(q: np.ndarray = q, ref: np.ndarray = ref) -> ParameterSet:
            return baseline(nominal, q, ref)

        def lm(q: np.ndarray = q, ref: np.ndarray = ref) -> ParameterSet:
            return lm_analytic(nominal, q, ref)

        # Interleaved, best of each: a load spike on the shared machine hits all alike. Each
        # round runs them in the next of the six orders, so that each runs right after each as
        # often: one run after the 2-point baseline (47 MiB) finds the memory it needs handed
        # back to the system and page-faults it in anew (identify() took 1.4 ms longer at
        # 2,000 poses when it always came right after it).
        tasks = (ours, lm, theirs)
        orders = list(itertools.permutations(range(len(tasks))))
        times = [[0.0] * len(tasks) for _ in range(repeats)]
        for k in range(repeats):
            for i in orders[k % len(orders)]:
                times[k][i] = timeit.timeit(tasks[i], number=1)
        t_ours, t_lm, t_theirs = (min(column) for column in zip(*times, strict=True))
        err_ours, err_lm, err_theirs = (
            np.abs(probe_points(task(), q_val) - ref_val).max() for task in (ours, lm, theirs)
        )
        print(
            f"{n:>7} {t_ours * 1e3:>12.2f} {t_lm * 1e3:>8.1f} {t_lm / t_ours:>5.2f}x "
            f"{t_theirs * 1e3:>11.1f} {t_theirs / t_ours:>6.1f}x "
            f"{err_ours:>21.2e} {err_lm:>15.2e} {err_theirs:>20.2e} "
            f"{peak_mib(ours):>13.1f} {peak_mib(theirs):>12.1f}"
        )
        if n == SERVICE_POSES:
            run, store = service_run(nominal, q, ref)
            pairs = [
                (timeit.timeit(run, number=1), timeit.timeit(ours, number=1))
                for _ in range(SERVICE_REPEATS)
            ]
            t_service, t_alone = (min(column) for column in zip(*pairs, strict=True))
            print(
                f"  calibration service at {n} points (what the POST runs): "
                f"{t_service * 1e3:.1f} ms against identify() {t_alone * 1e3:.1f} ms: "
                f"{t_service / t_alone:.2f}x ({(t_service - t_alone) * 1e3:.1f} ms around it; "
                f"median of the pairs' ratios {np.median([s / a for s, a in pairs]):.2f}x)"
            )
            record = run()
            commit_ms = store.stats()["last_commit_ms"]
            model_ms, written_ms = response_bodies(record, SERVICE_REPEATS)
            print(
                f"  its response body: {written_ms:.1f} ms as the route writes it, against "
                f"{model_ms:.1f} ms through the response model ({model_ms / written_ms:.1f}x); "
                f"service + body {(t_service * 1e3 + written_ms) / (t_alone * 1e3):.2f}x identify()"
            )
            read_s = min(
                timeit.timeit(partial(store.calibration, record.id), number=1)
                for _ in range(SERVICE_REPEATS)
            )
            print(
                f"  its commit (durable, synchronous=FULL): {commit_ms:.1f} ms; reading the "
                f"report back (GET /v1/calibrations/{{id}}, before the body): {read_s * 1e3:.1f} ms"
            )


if __name__ == "__main__":
    if os.environ.get("OPENBLAS_NUM_THREADS") != "1":
        # One BLAS thread for both, set before OpenBLAS starts: on a shared machine the ratio
        # then measures the methods, not who lost the fight for the second core.
        environment = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
        os.execve(sys.executable, [sys.executable, *sys.argv], environment)
    main()
