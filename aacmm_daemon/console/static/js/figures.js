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

function sphere(result, mpe) {
  const passes = [judged(result.p_size_mm, mpe), judged(result.p_form_mm, mpe)];
  const rows = [
    h(
      "tr",
      {},
      h("th", { scope: "row" }, "P_Size (fitted − calibrated diameter)"),
      cell("fig-p-size", result.p_size_mm),
      h("td", { className: "num" }, mm(mpe)),
      h("td", {}, verdict(passes[0])),
    ),
    h(
      "tr",
      {},
      h("th", { scope: "row" }, "P_Form (radial range)"),
      cell("fig-p-form", result.p_form_mm),
      h("td", { className: "num" }, mm(mpe)),
      h("td", {}, verdict(passes[1])),
    ),
  ];
  return {
    passes,
    body: [
      table(["Figure", "Value", "MPE", "Result"], rows, {
        className: "figures",
        id: "sphere-table",
      }),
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
      table(
        ["Figure", "Value", "MPE", "Result"],
        [
          h(
            "tr",
            {},
            h("th", { scope: "row" }, "E_Uni (largest length error)"),
            cell("fig-e-uni", result.max_abs_error_mm),
            h("td", { className: "num" }, mm(mpe)),
            h("td", {}, verdict(passes[0])),
          ),
          h(
            "tr",
            {},
            h("th", { scope: "row" }, "Error range"),
            cell("fig-error-range", result.error_range_mm),
            h("td", {}, ""),
            h("td", {}, ""),
          ),
        ],
        { className: "figures", id: "length-table" },
      ),
      table(["Length", "Calibrated", "Measured", "Error", "Result"], rows, {
        className: "figures",
      }),
    ],
  };
}

function location(result, mpe) {
  const passes = [judged(result.l_dia_mm, mpe)];
  return {
    passes,
    body: [
      table(
        ["Figure", "Value", "MPE", "Result"],
        [
          h(
            "tr",
            {},
            h("th", { scope: "row" }, "L_Dia (smallest sphere holding every centre, diameter)"),
            cell("fig-l-dia", result.l_dia_mm),
            h("td", { className: "num" }, mm(mpe)),
            h("td", {}, verdict(passes[0])),
          ),
        ],
        { className: "figures", id: "location-table" },
      ),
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
