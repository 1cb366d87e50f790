"""What a calibration report says about where it came from: date, software, sets, certificates.

A report read back years later must say when it was made, by which software and operator,
from which parameter set, and against which certified artefacts and instruments (their
certificate ids and stated uncertainties as given with the sessions), at which temperatures
when they were stated.
"""

from __future__ import annotations

import datetime
from collections.abc import Iterable
from typing import Any

from aacmm_daemon import __version__

TRACE_KEYS = ("certificate", "uncertainty_mm", "temperature_c", "instrument")


def artefact_entry(session_id: int, kind: str, artefact: dict[str, Any] | None) -> dict[str, Any]:
    """One session's artefact as the report names it, with what traceability needs from it."""
    artefact = artefact or {}
    entry: dict[str, Any] = {"session_id": session_id, "kind": kind, "id": artefact.get("id")}
    entry.update({k: artefact[k] for k in TRACE_KEYS if artefact.get(k) is not None})
    return entry


def traceability(
    *,
    operator: str | None = None,
    sessions: Iterable[dict[str, Any]] = (),
    parameter_sets: dict[str, int | None] | None = None,
    temperatures_c: Iterable[float] = (),
) -> dict[str, Any]:
    """The report's `traceability` entry (merge it into the report)."""
    temperatures = [float(t) for t in temperatures_c]
    listed = [dict(s) for s in sessions]
    temperatures += [float(s["temperature_c"]) for s in listed if "temperature_c" in s]
    return {
        "traceability": {
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
            "software": {"name": "aacmm-daemon", "version": __version__},
            "operator": operator,
            "parameter_sets": dict(parameter_sets or {}),
            "artefacts": listed,
            "certificates": sorted({str(s["certificate"]) for s in listed if "certificate" in s}),
            "temperature_c": (
                None if not temperatures else {"min": min(temperatures), "max": max(temperatures)}
            ),
        }
    }
