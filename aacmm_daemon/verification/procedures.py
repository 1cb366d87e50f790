"""Verification as a procedure: the standards' test plans, and a pass/fail against the MPE.

A figure alone does not verify an arm: the standards say how many positions, articulations
and repeats it must come from, and the arm's maximum permissible error (MPE) decides. A plan
here is checked against what was measured, and the result names every part that is missing;
`pass` is true only when the plan (if one was named) is complete and every decision figure is
within its MPE.

Plans (the project's reading of the standards; positions are sessions, one per placement):

- `asme-b89.4.22-spat`: SPAT in 3 cone positions (near, middle, far from the base) of at
  least 10 articulations each; the worst position is kept.
- `iso10360-12-probing`: P_Form and P_Size on the test sphere in 2 positions of 25 points each;
  the worse position is kept (for each figure).
- `iso10360-12-l-dia`: L_Dia.5x5:Art — 5 articulations (sessions) of 5 points on one sphere.
- `iso10360-12-e-uni`: E_Uni — the bar in 7 positions, each length measured 3 times.
- `asme-b89.4.22-volumetric`: the bar in 20 positions, once each.

Decision figures (compared with `mpe_mm`, a number for all of them or an object by figure):
spat `two_delta_max_mm`; sphere `p_form_mm` and |`p_size_mm`|; articulated location
`l_dia_mm`; e_uni and volumetric `max_abs_error_mm`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from aacmm_daemon.verification.inputs import VerificationError

DECISION_FIGURES: Mapping[str, tuple[str, ...]] = {
    "spat": ("two_delta_max_mm",),
    "sphere": ("p_form_mm", "p_size_mm"),
    "articulated_location": ("l_dia_mm",),
    "location": ("l_dia_mm",),
    "e_uni": ("max_abs_error_mm",),
    "length": ("max_abs_error_mm",),
    "volumetric": ("max_abs_error_mm",),
}


@dataclass(frozen=True)
class Plan:
    """What a standard's test needs: positions (sessions), and points or repeats in each."""

    name: str
    standard: str
    test: str
    positions: int
    per_position: int
    unit: str
    """What `per_position` counts: articulations, points or repeats."""

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "standard": self.standard,
            "test": self.test,
            "positions": self.positions,
            "per_position": self.per_position,
            "unit": self.unit,
        }


PLANS: Mapping[str, Plan] = {
    plan.name: plan
    for plan in (
        Plan("asme-b89.4.22-spat", "ASME B89.4.22 SPAT", "spat", 3, 10, "articulations"),
        Plan("iso10360-12-probing", "ISO 10360-12 P_Form, P_Size", "sphere", 2, 25, "points"),
        Plan("iso10360-12-l-dia", "ISO 10360-12 L_Dia.5x5:Art", "location", 5, 5, "points"),
        Plan("iso10360-12-e-uni", "ISO 10360-12 E_Uni", "length", 7, 3, "repeats"),
        Plan(
            "asme-b89.4.22-volumetric", "ASME B89.4.22 volumetric", "volumetric", 20, 1, "repeats"
        ),
    )
}


def plan_named(name: str, test: str) -> Plan:
    plan = PLANS.get(name)
    if plan is None:
        raise VerificationError(f"unknown procedure {name!r}; known: {', '.join(PLANS)}")
    if plan.test != test:
        raise VerificationError(f"procedure {name!r} is a {plan.test} test, not {test}")
    return plan


def plan_status(plan: Plan, counts: Sequence[int]) -> dict[str, Any]:
    """The plan, what was found (per position) and every part that is missing."""
    missing = []
    if len(counts) < plan.positions:
        missing.append(
            f"{plan.positions - len(counts)} more position(s): the plan needs {plan.positions}, "
            f"{len(counts)} measured"
        )
    for k, count in enumerate(counts):
        if count < plan.per_position:
            missing.append(
                f"position {k + 1}: {plan.per_position - count} more {plan.unit} "
                f"({count} of {plan.per_position})"
            )
    return {
        **plan.to_dict(),
        "found": list(counts),
        "complete": not missing,
        "missing": missing,
    }


def _limits(mpe_mm: float | Mapping[str, float], figures: Sequence[str]) -> dict[str, float]:
    if isinstance(mpe_mm, Mapping):
        unknown = sorted(set(mpe_mm) - set(figures))
        if unknown:
            raise VerificationError(
                f"mpe_mm names {', '.join(unknown)}, which this test does not decide on "
                f"(its figures: {', '.join(figures)})"
            )
        limits = {k: float(v) for k, v in mpe_mm.items()}
    else:
        limits = dict.fromkeys(figures, float(mpe_mm))
    for name, value in limits.items():
        if not math.isfinite(value) or value <= 0.0:
            raise VerificationError(f"mpe_mm for {name} must be a positive number of mm")
    return limits


def judge(
    figures: Mapping[str, Any],
    mpe_mm: float | Mapping[str, float] | None,
    procedure: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """`pass`, `mpe_mm` and one check per decision figure, to merge into the result."""
    if mpe_mm is None:
        return {} if procedure is None else {"procedure": dict(procedure)}
    decided = DECISION_FIGURES[str(figures["test"])]
    limits = _limits(mpe_mm, decided)
    checks = [
        {
            "figure": name,
            "value_mm": float(figures[name]),
            "mpe_mm": limit,
            "pass": abs(float(figures[name])) <= limit,
        }
        for name, limit in limits.items()
    ]
    complete = procedure is None or bool(procedure["complete"])
    result: dict[str, Any] = {
        "mpe_mm": mpe_mm if not isinstance(mpe_mm, Mapping) else dict(mpe_mm),
        "pass": complete and all(c["pass"] for c in checks),
        "checks": checks,
    }
    if procedure is not None:
        result["procedure"] = dict(procedure)
    return result


def worst(results: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Of one test at several positions, the position with the worst decision figure(s).

    With two decision figures (sphere), each is taken from its own worst position."""
    decided = DECISION_FIGURES[str(results[0]["test"])]
    first = max(results, key=lambda r: abs(float(r[decided[0]])))
    kept = dict(first)
    for name in decided[1:]:
        kept[name] = max((float(r[name]) for r in results), key=abs)
    kept["positions"] = [dict(r) for r in results]
    return kept
