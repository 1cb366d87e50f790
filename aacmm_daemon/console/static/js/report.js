// The calibration report on screen: why a calibration is good or bad, not just a number.
// Residuals before and after per axis (plots and figures), per-point residuals with outliers
// marked, warnings, the parameter changes with their uncertainties, and the comparison with
// the active set. Fields a daemon does not report yet are left out with a note.

import { h, table } from "./dom.js";
import { mm, num, quantity } from "./format.js";
import { groupedBars, pointBars } from "./plot.js";

const AXES = ["x", "y", "z", "distance"];

/** A parameter set's value by its INTERFACES name (a1, theta3, probe_z, ...). */
export function parameterValue(set, name) {
  if (name.startsWith("probe_")) return set.probe_mm["xyz".indexOf(name.slice(6))];
  const match = /^(a|d|theta|alpha)([1-6])$/.exec(name);
  const key = { a: "a_mm", d: "d_mm", theta: "theta_deg", alpha: "alpha_deg" }[match[1]];
  return set.joints[Number(match[2]) - 1][key];
}

function residualSection(title, prefix, stats) {
  const rows = AXES.map((axis) =>
    h(
      "tr",
      {},
      h("th", { scope: "row" }, axis),
      ...["before", "after"].flatMap((when) => [
        h(
          "td",
          { className: "num", id: `${prefix}-${when}-max-${axis}` },
          mm(stats[when][axis].max_mm),
        ),
        h(
          "td",
          { className: "num", id: `${prefix}-${when}-rms-${axis}` },
          mm(stats[when][axis].rms_mm),
        ),
      ]),
    ),
  );
  return h(
    "div",
    { className: "residuals" },
    h("h4", {}, `${title}${stats.poses ? ` (${stats.poses} poses)` : ""}`),
    h(
      "div",
      { className: "plots" },
      groupedBars({
        title: `${title}: rms per axis, before and after`,
        groups: AXES,
        series: [
          { name: "before", className: "before", values: AXES.map((a) => stats.before[a].rms_mm) },
          { name: "after", className: "after", values: AXES.map((a) => stats.after[a].rms_mm) },
        ],
      }),
      table(["Axis", "max before", "rms before", "max after", "rms after"], rows, {
        className: "figures",
        id: `${prefix}-table`,
      }),
    ),
  );
}

/** The strongest correlations between free parameters, from the covariance when reported. */
export function correlations(covariance, count = 5) {
  if (!covariance?.matrix_mm_deg) return [];
  const { parameters: names, matrix_mm_deg: c } = covariance;
  const pairs = [];
  for (let i = 0; i < names.length; i += 1) {
    for (let j = i + 1; j < names.length; j += 1) {
      const scale = Math.sqrt(c[i][i] * c[j][j]);
      if (scale > 0) pairs.push({ a: names[i], b: names[j], r: c[i][j] / scale });
    }
  }
  return pairs.sort((p, q) => Math.abs(q.r) - Math.abs(p.r)).slice(0, count);
}

/** Identifiability at a glance: a value near zero is a combination the data cannot see. */
function singularValues(report) {
  const values = report.singular_values || [];
  if (!values.length) return null;
  return h(
    "div",
    { id: "calib-singular" },
    groupedBars({
      title: "Singular values of the scaled Jacobian (largest first)",
      groups: values.map((_, i) => String(i + 1)),
      series: [{ name: "σ", className: "after", values }],
      unit: "",
    }),
    h(
      "p",
      { className: "hint" },
      `Dimensionless; ${report.rank} of ${values.length} are above the rank tolerance` +
        (report.sensitivity === undefined
          ? "."
          : `; the weakest identified combination is ${num(report.sensitivity, 3)}.`),
    ),
  );
}

function warnings(report) {
  const items = (report.warnings || []).map((w) =>
    h(
      "li",
      { className: "warning", dataset: { code: w.code } },
      h("strong", {}, w.code.replaceAll("_", " ")),
      ": ",
      w.message,
    ),
  );
  const fixed = (report.dependencies || []).map((d) =>
    h(
      "li",
      {},
      `${d.fixed ?? d.parameters.join(", ")} held: ${d.reason && !d.relation.includes(d.reason) ? `${d.reason}: ` : ""}${d.relation}`,
    ),
  );
  const structure = (report.structure?.summary || []).map((line) => h("li", {}, line));
  const strongest = correlations(report.covariance);
  const correlated = strongest.length
    ? h(
        "li",
        { id: "calib-correlations" },
        "Strongest correlations between free parameters (from the covariance): ",
        strongest.map((p) => `${p.a}–${p.b} ${p.r.toFixed(3)}`).join(", "),
        ".",
      )
    : null;
  return [
    h("h4", {}, "Warnings"),
    report.warnings === undefined
      ? h(
          "p",
          { className: "hint", id: "calib-warnings" },
          "This daemon does not grade its calibrations (no warnings field); read the notes below.",
        )
      : items.length
        ? h("ul", { id: "calib-warnings" }, items)
        : h("p", { id: "calib-warnings" }, "No warnings."),
    h("h4", {}, "What the data can and cannot determine"),
    h("ul", { className: "notes" }, structure, fixed, correlated),
    singularValues(report),
  ];
}

/**
 * Per-point residuals the console can work out itself when the daemon does not report them:
 * a reference point's residual is its position recomputed with the candidate set minus its
 * reference. Artefact observations need the fitted artefact, so they are left out.
 */
export async function referenceResiduals(report, get) {
  const sessions = (report.observations || []).filter((o) => o.observation === "reference_points");
  const points = [];
  for (const { session_id: sessionId } of sessions) {
    const list = await get(`v1/sessions/${sessionId}/points?parameters=${report.parameter_set_id}`);
    for (const p of list.points) {
      if (!p.reference_mm) continue;
      const residual = [
        p.x_mm - p.reference_mm[0],
        p.y_mm - p.reference_mm[1],
        p.z_mm - p.reference_mm[2],
      ];
      points.push({ session_id: sessionId, point_id: p.id, residual_mm: residual, outlier: false });
    }
  }
  return points;
}

function perPoint(report, computed) {
  const reported = Array.isArray(report.points);
  if (!reported && !computed?.length) {
    return h(
      "p",
      { className: "hint", id: "calib-points" },
      "Per-point residuals: this daemon does not report them, and for artefact observations the console cannot work them out.",
    );
  }
  const source = reported ? report.points : computed;
  const points = source.map((p, i) => ({
    label: `#${i + 1}${p.point_id ? ` (point ${p.point_id})` : ""}`,
    value: Math.hypot(...p.residual_mm),
    outlier: Boolean(p.outlier),
  }));
  const outliers = source.filter((p) => p.outlier);
  return h(
    "div",
    { id: "calib-points" },
    pointBars({ title: "Residual of every observation after calibration", points }),
    reported
      ? null
      : h(
          "p",
          { className: "hint" },
          "Computed by the console for the reference points (each point recomputed with the candidate set, minus its reference); this daemon judges no outliers.",
        ),
    h(
      "p",
      {},
      outliers.length
        ? `Outliers (✕): ${outliers.map((p) => `point ${p.point_id} of session ${p.session_id}`).join(", ")}.`
        : "No observation was marked as an outlier.",
    ),
  );
}

function parameterTable(report, active) {
  const rows = report.table.map((row) => {
    const current = active ? parameterValue(active.parameters, row.name) : null;
    const diff = current === null ? null : row.identified - current;
    return h(
      "tr",
      { dataset: { parameter: row.name } },
      h("th", { scope: "row" }, row.name),
      h("td", {}, row.role),
      h("td", { className: "num" }, quantity(row.nominal, row.unit, 6)),
      h("td", { className: "num" }, quantity(row.identified, row.unit, 6)),
      h(
        "td",
        { className: "num", id: `param-change-${row.name}` },
        quantity(row.change, row.unit, 6),
      ),
      h(
        "td",
        { className: "num", id: `param-unc-${row.name}` },
        row.uncertainty === null || row.uncertainty === undefined
          ? "—"
          : `± ${quantity(row.uncertainty, row.unit, 6)}`,
      ),
      h("td", { className: "num" }, current === null ? "—" : quantity(current, row.unit, 6)),
      h(
        "td",
        { className: "num", id: `param-vs-active-${row.name}` },
        diff === null ? "—" : quantity(diff, row.unit, 6),
      ),
    );
  });
  const activeLabel = active ? `active set ${active.id}` : "active set";
  return table(
    [
      "Parameter",
      "Role",
      "Start",
      "Identified",
      "Change",
      "Std. uncertainty",
      activeLabel,
      `Identified − ${activeLabel}`,
    ],
    rows,
    { className: "figures", id: "param-table" },
  );
}

export function calibrationReport(report, active, computed = null) {
  const predicted = report.predicted_error_mm;
  return [
    h("h3", {}, `Calibration ${report.id}`),
    h(
      "dl",
      { className: "pairs" },
      h("dt", {}, "Candidate parameter set"),
      h("dd", { id: "calib-candidate" }, String(report.parameter_set_id)),
      h("dt", {}, "Started from set"),
      h("dd", {}, String(report.nominal_parameter_set_id)),
      h("dt", {}, "Sessions"),
      h(
        "dd",
        {},
        report.session_ids.join(", "),
        report.validation_session_ids.length
          ? `; validation ${report.validation_session_ids.join(", ")}`
          : "",
      ),
      h("dt", {}, "Rank"),
      h("dd", { id: "calib-rank" }, `${report.rank} of ${report.parameter_count} free parameters`),
      h("dt", {}, "Fixed"),
      h("dd", {}, report.fixed.join(", ") || "none"),
      h("dt", {}, "Solver"),
      h(
        "dd",
        {},
        report.solver
          ? `${report.solver.converged ? "converged" : "did NOT converge"} in ${report.solver.iterations} iterations`
          : "—",
      ),
      h("dt", {}, "Residual σ"),
      h("dd", {}, mm(report.residual_sigma_mm)),
      h("dt", {}, "Predicted point error"),
      h(
        "dd",
        { id: "calib-predicted" },
        predicted
          ? `rms ${mm(predicted.rms)}, max ${mm(predicted.max)}`
          : "not reported by this daemon",
      ),
    ),
    warnings(report),
    h("h4", {}, "Residuals"),
    residualSection("Calibration poses", "res", report.residuals),
    report.validation
      ? residualSection("Validation poses", "val", report.validation)
      : h(
          "p",
          { className: "hint" },
          "No validation sessions: activation compares on the calibration points.",
        ),
    h("h4", {}, "Per-point residuals"),
    perPoint(report, computed),
    h("h4", {}, "Parameters (mm and degrees)"),
    parameterTable(report, active),
    h(
      "p",
      { className: "hint" },
      `Values in mm and degrees; uncertainties are standard (1σ). ${num(report.parameter_count, 0)} parameters were free.`,
    ),
  ];
}
