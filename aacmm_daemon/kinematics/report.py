"""The calibration report: the JSON document and its human-readable rendering.

The text is rendered from the JSON document rather than from the result object, so a report
read back from the store prints exactly as it did when it was made.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from aacmm_daemon.kinematics.conditioning import SENSITIVITY_TOLERANCE
from aacmm_daemon.kinematics.error_model import model_label
from aacmm_daemon.kinematics.identifiability import PREFERENCE_TOLERANCE, RANK_TOLERANCE
from aacmm_daemon.kinematics.parameters import ParameterSet, external_unit
from aacmm_daemon.kinematics.solver import STEP_TOLERANCE_MM
from aacmm_daemon.kinematics.statistics import STAT_KEYS
from aacmm_daemon.kinematics.structure import MOTION_TOLERANCE

if TYPE_CHECKING:
    from aacmm_daemon.kinematics.identification import IdentificationResult


def _role(name: str, result: IdentificationResult) -> str:
    if name in result.fixed:
        return "fixed"
    if name in result.identified:
        return "identified"
    return "not free"


def _temperatures(parameters: ParameterSet) -> list[float] | None:
    """The link temperatures (°C, links 1..6 and the probe) the data were fitted at."""
    thermal = parameters.terms.thermal
    if thermal is None or thermal.temperatures_c is None:
        return None
    return list(thermal.temperatures_c)


def report_dict(result: IdentificationResult, *, point_columns: bool = False) -> dict[str, Any]:
    """Everything a technician or a later audit needs, in mm and degrees; with
    `point_columns` its `points` are the entries as columns (a PointResiduals), not dicts."""
    nominal, identified, trust = result.nominal, result.parameters, result.assessment
    table = [
        {
            "name": name,
            "unit": external_unit(name),
            "role": _role(name, result),
            "nominal": before,
            "identified": after,
            "change": after - before,
            "uncertainty": result.uncertainties.get(name),
        }
        for name in identified.names
        for before, after in [(nominal.value(name), identified.value(name))]
    ]
    report: dict[str, Any] = {
        "model": model_label(identified.terms.blocks),
        "temperatures_c": _temperatures(nominal),
        "parameters": identified.to_dict(),
        "nominal": nominal.to_dict(),
        "free": list(result.free),
        "fixed": list(result.fixed),
        "identified": list(result.identified),
        "rank": result.rank,
        "parameter_count": len(result.free),
        "singular_values": list(result.singular_values),
        "sensitivity": result.sensitivity,
        "tolerances": {
            "rank": RANK_TOLERANCE,
            "preference": PREFERENCE_TOLERANCE,
            "sensitivity": SENSITIVITY_TOLERANCE,
            "motion": MOTION_TOLERANCE,
            "step_mm": STEP_TOLERANCE_MM,
        },
        "dependencies": [d.to_dict() for d in result.dependencies],
        "table": table,
        "uncertainties": dict(result.uncertainties),
        "solver": {
            "method": "levenberg-marquardt",
            "converged": result.converged,
            "iterations": result.iterations,
            "evaluations": result.evaluations,
        },
        "poses": result.poses,
        "equations": result.equations,
        "observation_summary": result.observations,
        "kinds": list(result.kinds),
        "structure": result.structure.to_dict(),
        "residual_sigma_mm": result.residual_sigma_mm,
        "unit_variance": result.unit_variance,
        "residuals": result.residuals,
        "artefacts": list(result.artefacts),
        "warnings": list(trust.warnings),
        "points": trust.point_residuals if point_columns else list(trust.points),
        "covariance": trust.covariance,
        "predicted_error_mm": trust.predicted_error_mm,
        "variance_components": list(trust.variance_components),
        "robust": dict(trust.robust),
    }
    if result.validation is not None:
        report["validation"] = result.validation
    return report


def _cell(value: float) -> str:
    """Fixed point like the paper's tables, but small figures in full so 1e-13 is not 0.000."""
    return f"{value:>10.6f}" if value == 0.0 or abs(value) >= 1e-3 else f"{value:>10.2e}"


def _stats_table(title: str, section: dict[str, Any], poses: int) -> list[str]:
    head = "  ".join(f"{k.removesuffix('_mm'):>10}" for k in STAT_KEYS)
    lines = [f"{title} ({poses} poses), mm", f"{'':10}{'before':^48}|{'after':^48}"]
    lines.append(f"{'':10}{head}  |{head}")
    for axis in ("x", "y", "z", "distance"):
        row = [
            "  ".join(_cell(section[when][axis][k]) for k in STAT_KEYS)
            for when in ("before", "after")
        ]
        lines.append(f"{axis:<10}{row[0]}  |{row[1]}")
    return lines


def _kind_lines(title: str, section: dict[str, Any]) -> list[str]:
    """One line per observation kind: what its residual is and its max and rms before/after."""
    lines = [f"{title}, mm"]
    for kind, label, part in (
        ("reference_points", "reference points: error against the reference", "distance"),
        ("fixed_points", "fixed points: deviation from the fitted seat", "distance"),
        ("distances", "distances: length error", None),
        ("spheres", "spheres: radial error", None),
    ):
        if kind not in section:
            continue
        figures = [
            section[kind][when] if part is None else section[kind][when][part]
            for when in ("before", "after")
        ]
        lines.append(
            f"  {label:<48} max {_cell(figures[0]['max_mm'])} rms {_cell(figures[0]['rms_mm'])}"
            f"  |  max {_cell(figures[1]['max_mm'])} rms {_cell(figures[1]['rms_mm'])}"
        )
    return lines


def _artefact_lines(artefacts: list[dict[str, Any]]) -> list[str]:
    lines = ["Artefacts identified with the arm (base frame, mm, ± standard uncertainty):"]
    for item in artefacts:
        spread = item["uncertainty_mm"] or [None] * 3
        cells = "  ".join(
            f"{v:>11.4f} ± {'-' if u is None else f'{u:.1e}'}"
            for v, u in zip(item["position_mm"], spread, strict=True)
        )
        lines.append(f"  {item['kind']:<12}{item['id']:<14}{cells}")
    return lines


def _trust_lines(report: dict[str, Any]) -> list[str]:
    """Predicted error, variance components, robust fitting and the warnings."""
    lines: list[str] = []
    predicted = report.get("predicted_error_mm")
    if predicted:
        sample = predicted["workspace"]
        lines.append(
            f"Predicted error over the workspace ({sample['poses']} seeded poses within the "
            f"joint ranges): rms {1e3 * predicted['rms']:.3g} µm, max {1e3 * predicted['max']:.3g}"
            f" µm (at the measured poses rms {1e3 * predicted['at_measured_poses']['rms']:.3g} µm)"
        )
    for c in report.get("variance_components", []):
        estimated = c["estimated_mm"]
        lines.append(
            f"  {c['kind']:<10} {'assumed' if c.get('assumed') else 'stated'} "
            f"{1e3 * c['stated_mm']:.3g} µm, estimated "
            + ("-" if estimated is None else f"{1e3 * estimated:.3g} µm")
            + f" (chi-square {c['chi_square']:.3g} on {c['redundancy']:.3g} dof)"
        )
    robust = report.get("robust")
    if robust:
        state = (
            "applied" if robust["applied"] else "not needed" if robust["mode"] == "auto" else "off"
        )
        lines.append(f"Robust fitting ({robust['mode']}): {state}; {robust['outliers']} outlier(s)")
    warnings = report.get("warnings", [])
    lines.append("Warnings:" if warnings else "No warnings.")
    lines += [f"  [{w['code']}] {w['message']}" for w in warnings]
    return lines


def format_report(report: dict[str, Any]) -> str:
    """A plain-text report: rank, singular values, fixed parameters, values, residual tables."""
    solver = report["solver"]
    sigma = report["residual_sigma_mm"]
    lines = [
        f"Calibration from {report['poses']} poses ({report['equations']} equations), "
        f"{report['parameter_count']} free parameters",
        f"Observations: {report['observation_summary']}",
        *(f"  {line}" for line in report["structure"]["summary"]),
        f"Rank {report['rank']} of {report['parameter_count']} "
        f"(singular values below {report['tolerances']['rank']:g} x the largest count as zero)",
        "Singular values of the column-scaled Jacobian (mm rms per mm rms):",
        "  " + " ".join(f"{s:.3g}" for s in report["singular_values"]),
        f"Weakest identified combination: {report['sensitivity']:.3g} "
        f"(must be at least {report['tolerances']['sensitivity']:g})",
    ]
    if report["dependencies"]:
        lines.append("Fixed at nominal, with the reason:")
        lines += [f"  {d['fixed']:<8} {d['relation']}" for d in report["dependencies"]]
    else:
        lines.append("No parameter had to be fixed.")
    state = "converged" if solver["converged"] else "did NOT converge"
    lines.append(
        f"Levenberg-Marquardt {state} in {solver['iterations']} iterations; residual standard "
        f"deviation {'-' if sigma is None else f'{sigma:.3g}'} mm"
        + (
            ""
            if report["unit_variance"] is None
            else f", unit variance {report['unit_variance']:.3g}"
        )
    )
    lines.append(
        f"{'parameter':<10}{'unit':<6}{'role':<12}{'nominal':>14}{'identified':>14}"
        f"{'change':>12}{'std. unc.':>11}"
    )
    for row in report["table"]:
        unc = row["uncertainty"]
        lines.append(
            f"{row['name']:<10}{row['unit']:<6}{row['role']:<12}{row['nominal']:>14.6f}"
            f"{row['identified']:>14.6f}{row['change']:>+12.6f}"
            f"{'-' if unc is None else f'{unc:.2e}':>11}"
        )
    if report["artefacts"]:
        lines += _artefact_lines(report["artefacts"])
    lines += _stats_table(
        "Residuals on the identification poses", report["residuals"], report["poses"]
    )
    lines += _kind_lines("Per kind (before | after)", report["residuals"]["by_kind"])
    if "validation" in report:
        validation = report["validation"]
        lines += _stats_table("Residuals on the validation poses", validation, validation["poses"])
        lines += _kind_lines("Validation per kind (before | after)", validation["by_kind"])
    lines += _trust_lines(report)
    return "\n".join(lines)
