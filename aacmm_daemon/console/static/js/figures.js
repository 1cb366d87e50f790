// Verification figures against the arm's MPE. The daemon's own `pass` and `range_mm` /
// `two_delta_max_mm` are shown when it reports them; otherwise the console derives them from
// the figures it does report and says so on the page.

import { h, table, verdict } from "./dom.js";
import { mm } from "./format.js";

const AXES = ["x", "y", "z"];

function judged(value, mpe) {
  return mpe === null || mpe === undefined ? null : Math.abs(value) <= mpe;
}

function cell(id, value) {
  return h("td", { className: "num", id }, mm(value));
}

function spat(result, mpe, notes) {
  let range = result.range_mm;
  if (!range) {
    range = Object.fromEntries(AXES.map((a) => [a, 2 * result.half_range_mm[a]]));
    notes.push(
      "Range (max − min) is computed by the console as 2 × the half range the daemon reports.",
    );
  }
  let twoDelta = result.two_delta_max_mm;
  if (twoDelta === undefined) {
    twoDelta = 2 * result.max_radial_mm;
    notes.push("2δmax is computed by the console as 2 × the largest radial deviation (δmax).");
  }
  const passes = AXES.map((a) => judged(range[a], mpe));
  const rows = AXES.map((a, i) =>
    h(
      "tr",
      {},
      h("th", { scope: "row" }, a),
      cell(`fig-range-${a}`, range[a]),
      cell(`fig-half-${a}`, result.half_range_mm[a]),
      cell(`fig-2sigma-${a}`, result.two_sigma_mm[a]),
      h("td", { className: "num" }, mm(mpe)),
      h("td", { id: `verdict-${a}` }, verdict(passes[i])),
    ),
  );
  return {
    passes,
    body: [
      table(["Axis", "Range (max − min)", "Half range", "2σ", "MPE", "Result"], rows, {
        className: "figures",
        id: "spat-table",
      }),
      table(
        ["Figure", "Value"],
        [
          h(
            "tr",
            {},
            h("th", { scope: "row" }, "2δmax (twice the largest radial deviation)"),
            cell("fig-2dmax", twoDelta),
          ),
          h(
            "tr",
            {},
            h("th", { scope: "row" }, "δmax (largest radial deviation from the mean point)"),
            cell("fig-max-radial", result.max_radial_mm),
          ),
          h(
            "tr",
            {},
            h("th", { scope: "row" }, "2s_SPAT (ASME)"),
            cell("fig-2s-spat", result.two_sigma_radial_mm),
          ),
          h(
            "tr",
            {},
            h("th", { scope: "row" }, "Largest distance between two points"),
            cell("fig-max-span", result.max_span_mm),
          ),
        ],
        { className: "figures" },
      ),
    ],
  };
}

/** A figure against the MPE: label, value, MPE, PASS/FAIL (MPE and verdict left blank when
 * undefined: a figure no MPE applies to). */
function mpeRow(label, id, value, mpe, pass) {
  return h(
    "tr",
    {},
    h("th", { scope: "row" }, label),
    cell(id, value),
    h("td", { className: "num" }, mpe === undefined ? "" : mm(mpe)),
    h("td", {}, pass === undefined ? "" : verdict(pass)),
  );
}

function mpeTable(id, rows) {
  return table(["Figure", "Value", "MPE", "Result"], rows, { className: "figures", id });
}

function sphere(result, mpe) {
  const passes = [judged(result.p_size_mm, mpe), judged(result.p_form_mm, mpe)];
  return {
    passes,
    body: [
      mpeTable("sphere-table", [
        mpeRow(
          "P_Size (fitted − calibrated diameter)",
          "fig-p-size",
          result.p_size_mm,
          mpe,
          passes[0],
        ),
        mpeRow("P_Form (radial range)", "fig-p-form", result.p_form_mm, mpe, passes[1]),
      ]),
      h(
        "p",
        {},
        `Measured diameter ${mm(result.measured_diameter_mm)}; calibrated ${mm(result.calibrated_diameter_mm)}; probe ball ${mm(result.ball_diameter_mm)}; ${result.count} points.`,
      ),
    ],
  };
}

function length(result, mpe) {
  const passes = [judged(result.max_abs_error_mm, mpe)];
  const rows = result.measurements.map((m) =>
    h(
      "tr",
      {},
      h("td", {}, m.index),
      h("td", { className: "num" }, mm(m.calibrated_length_mm)),
      h("td", { className: "num" }, mm(m.measured_length_mm)),
      h("td", { className: "num" }, mm(m.error_mm)),
      h("td", {}, verdict(judged(m.error_mm, mpe))),
    ),
  );
  return {
    passes,
    body: [
      mpeTable("length-table", [
        mpeRow(
          "E_Uni (largest length error)",
          "fig-e-uni",
          result.max_abs_error_mm,
          mpe,
          passes[0],
        ),
        mpeRow("Error range", "fig-error-range", result.error_range_mm),
      ]),
      table(["Length", "Calibrated", "Measured", "Error", "Result"], rows, {
        className: "figures",
      }),
    ],
  };
}

function location(result, mpe) {
  const passes = [judged(result.l_dia_mm, mpe)];
  const label = "L_Dia (smallest sphere holding every centre, diameter)";
  return {
    passes,
    body: [
      mpeTable("location-table", [mpeRow(label, "fig-l-dia", result.l_dia_mm, mpe, passes[0])]),
      h("p", {}, `${result.count} articulations.`),
    ],
  };
}

const RENDERERS = {
  spat,
  sphere,
  articulated_location: location,
  e_uni: length,
  volumetric: length,
};

/** The figures of a stored verification against `mpe` (mm, or null): {pass, source, body}. */
export function figures(result, mpe) {
  const notes = [];
  const limit = result.mpe_mm ?? mpe ?? null;
  const { passes, body } = RENDERERS[result.test](result, limit, notes);
  let pass = null;
  let source = "No MPE was given, so there is no verdict.";
  if (typeof result.pass === "boolean") {
    pass = result.pass;
    source = `Verdict by the daemon against its MPE of ${mm(limit)}.`;
  } else if (limit !== null) {
    pass = passes.every(Boolean);
    source = `Verdict by the console: PASS only when every figure above is within the MPE of ${mm(limit)}.`;
  }
  return { pass, source, notes, body, mpe: limit };
}

/** The one figure a history line shows for a test. */
export function mainFigure(result) {
  switch (result.test) {
    case "spat":
      return `2δmax ${mm(result.two_delta_max_mm ?? 2 * result.max_radial_mm)}`;
    case "sphere":
      return `P_Form ${mm(result.p_form_mm)}`;
    case "articulated_location":
      return `L_Dia ${mm(result.l_dia_mm)}`;
    default:
      return `E_Uni ${mm(result.max_abs_error_mm)}`;
  }
}
