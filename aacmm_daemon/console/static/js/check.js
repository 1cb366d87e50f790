// Guided field check: SPAT, sphere (P_Size, P_Form), length (E_Uni) and articulated location
// (L_Dia). The technician picks the test and the arm's MPE; the page guides the touches, runs
// the verification on the daemon and shows the figures against the MPE, with a printable report.

import { get, post } from "./api.js";
import { clear, field, h, select, table, verdict } from "./dom.js";
import { mm, time } from "./format.js";
import { figures, mainFigure } from "./figures.js";
import { Procedure } from "./guide.js";
import { daemon, onDevice } from "./state.js";
import { busy, toast } from "./ui.js";

const TESTS = {
  spat: {
    label: "SPAT: single-point articulation test (ASME B89.4.22)",
    count: 10,
    mpeHint:
      "the arm's single-point articulation specification, compared with each axis's range (max − min)",
    stages: (o) => [
      {
        label: `cone "${o.id}"`,
        session: { name: `SPAT ${o.id}`, kind: "spat", artefact: { id: o.id } },
        count: o.count,
        instruction: (n, c) =>
          `Seat the probe in the cone "${o.id}" with the elbow in a new position (turn the arm around the seat), then press the probe button. Point ${n + 1} of ${c}.`,
        scenario: {
          kind: "cone",
          id: o.id,
          position_mm: [700, 0, 0],
          count: o.count,
          seed: o.seed,
        },
      },
    ],
  },
  sphere: {
    label: "Sphere: P_Size and P_Form (ISO 10360-12)",
    count: 25,
    mpeHint: "the arm's P_Size / P_Form specification",
    stages: (o) => [
      {
        label: `sphere ${o.id}`,
        session: {
          name: `Sphere ${o.id}`,
          kind: "sphere",
          artefact: {
            id: o.id,
            diameter_mm: o.diameter,
            ...(o.ball === null ? {} : { ball_diameter_mm: o.ball }),
          },
        },
        count: o.count,
        instruction: (n, c) =>
          `Touch the sphere "${o.id}" at a new spot, spreading the points over its upper half, then press the probe button. Point ${n + 1} of ${c}.`,
        scenario: {
          kind: "sphere",
          id: o.id,
          center_mm: [700, 0, 100],
          count: o.count,
          diameter_mm: o.diameter,
          ball_diameter_mm: o.ball ?? 6,
          seed: o.seed,
        },
      },
    ],
  },
  length: {
    label: "Length: E_Uni with a length bar (ISO 10360-12)",
    count: 3,
    countLabel: "Touches per end",
    mpeHint: "the arm's E_Uni specification (largest length error)",
    stages: (o) => [
      {
        label: `bar ${o.id}, ${mm(o.length, 3)}`,
        session: {
          name: `E_Uni ${o.id}`,
          kind: "length_bar",
          artefact: { id: o.id, length_mm: o.length },
        },
        count: 2 * o.count,
        instruction: (n, c) =>
          n < c / 2
            ? `Seat the probe in the FIRST end of bar ${o.id} (${o.id}-a), a new articulation each time. Touch ${n + 1} of ${c / 2} on this end.`
            : `Now seat the probe in the SECOND end of bar ${o.id} (${o.id}-b). Touch ${n + 1 - c / 2} of ${c / 2} on this end.`,
        scenario: {
          kind: "length_bar",
          id: o.id,
          center_mm: [800, -100, 150],
          direction: [1, 1, 1],
          length_mm: o.length,
          touches: o.count,
          seed: o.seed,
        },
      },
    ],
  },
  location: {
    label: "Articulated location: L_Dia, 5 points × 5 articulations (ISO 10360-12)",
    count: 5,
    countLabel: "Articulations",
    mpeHint: "the arm's L_Dia specification",
    stages: (o) =>
      Array.from({ length: o.count }, (_, k) => ({
        label: `sphere ${o.id}, articulation ${k + 1} of ${o.count}`,
        session: {
          name: `L_Dia ${o.id} articulation ${k + 1}`,
          kind: "location",
          artefact: {
            id: o.id,
            diameter_mm: o.diameter,
            ...(o.ball === null ? {} : { ball_diameter_mm: o.ball }),
          },
        },
        count: 5,
        instruction: (n, c) =>
          `Articulation ${k + 1}: keep the elbow in one position and touch the sphere "${o.id}" at 5 spread points. Point ${n + 1} of ${c}.`,
        scenario: {
          kind: "sphere",
          id: o.id,
          center_mm: [700, 0, 100],
          count: 5,
          diameter_mm: o.diameter,
          ball_diameter_mm: o.ball ?? 6,
          seed: o.seed + k,
        },
      })),
  },
};

function report(record, mpe) {
  const result = record.result;
  const shown = figures(result, mpe);
  const device = daemon.device || {};
  return h(
    "article",
    { className: "card wide report", id: "check-report" },
    h("h3", {}, "Verification report"),
    h(
      "p",
      { className: "overall" },
      "Result: ",
      verdict(shown.pass, { id: "verdict-overall" }),
      " ",
      h("span", { className: "hint" }, shown.source),
    ),
    h(
      "dl",
      { className: "pairs" },
      h("dt", {}, "Test"),
      h("dd", {}, result.standard),
      h("dt", {}, "Verification"),
      h("dd", { id: "check-id" }, `${record.id}, ${time(record.created)}`),
      h("dt", {}, "Sessions"),
      h("dd", {}, record.session_ids.join(", ")),
      h("dt", {}, "Parameter set"),
      h("dd", {}, String(record.parameter_set_id)),
      h("dt", {}, "Points"),
      h("dd", {}, String(result.count)),
      h("dt", {}, "MPE"),
      h("dd", { id: "check-mpe" }, mm(shown.mpe)),
      h("dt", {}, "Arm"),
      h(
        "dd",
        {},
        `${device.serial ?? "—"}, firmware ${device.firmware ?? "—"} (${device.mode ?? ""})`,
      ),
    ),
    shown.body,
    shown.notes.map((note) => h("p", { className: "hint note" }, note)),
  );
}

export const checkScreen = {
  build(section) {
    const setup = h("form", { className: "card wide", id: "check-setup" });
    const guide = h("div", { className: "card wide", id: "check-guide", hidden: true });
    const result = h("div", { id: "check-result" });
    const history = h("div", { id: "check-history" });
    const test = select(
      "Test",
      Object.entries(TESTS).map(([k, t]) => [k, t.label]),
      { id: "check-test" },
    );
    const mpe = field("MPE (mm)", {
      id: "check-mpe-input",
      type: "number",
      step: "any",
      min: "0",
      value: "0.020",
    });
    const mpeHint = h("p", { className: "hint", id: "check-mpe-hint" });
    const countField = field("Points", { id: "check-count", type: "number", min: "1", step: "1" });
    const artefact = field("Artefact id", { id: "check-artefact", value: "cone-A" });
    const diameter = field("Sphere diameter (mm)", {
      id: "check-diameter",
      type: "number",
      step: "any",
      value: "25.4",
    });
    const ball = field("Probe ball diameter (mm)", {
      id: "check-ball",
      type: "number",
      step: "any",
      placeholder: "active probe's",
    });
    const barLength = field("Calibrated bar length (mm)", {
      id: "check-length",
      type: "number",
      step: "any",
      value: "600",
    });
    const seed = field(
      "Emulator seed",
      { id: "check-seed", type: "number", step: "1", value: "1" },
      "the emulated arm's articulations",
    );
    const start = h("button", { type: "submit", className: "primary", id: "check-start" }, "Start");
    const paint = () => {
      const chosen = TESTS[test.input.value];
      countField.input.value = chosen.count;
      countField.row.querySelector("label").textContent = chosen.countLabel || "Points";
      mpeHint.textContent = `MPE: ${chosen.mpeHint}.`;
      artefact.input.value = { spat: "cone-A", sphere: "S1", length: "bar-600", location: "S1" }[
        test.input.value
      ];
      diameter.row.hidden = ball.row.hidden = !["sphere", "location"].includes(test.input.value);
      barLength.row.hidden = test.input.value !== "length";
      seed.row.hidden = daemon.device?.mode !== "emulator";
    };
    test.input.addEventListener("change", paint);
    clear(
      setup,
      h("h3", {}, "Guided field check"),
      h(
        "p",
        {},
        "Pick the test and the arm's maximum permissible error (MPE). The page then says what to touch, counts the points, and judges the figures against the MPE.",
      ),
      h("div", { className: "inline" }, test.row, mpe.row, countField.row),
      mpeHint,
      h(
        "div",
        { className: "inline" },
        artefact.row,
        diameter.row,
        ball.row,
        barLength.row,
        seed.row,
      ),
      h("div", { className: "actions" }, start),
    );
    paint();
    const refreshHistory = async () => {
      const { verifications } = await get("v1/verifications");
      const rows = verifications
        .slice()
        .reverse()
        .map((v) => {
          const show = h(
            "button",
            { type: "button", className: "small", "aria-label": `Show verification ${v.id}` },
            "Show",
          );
          show.addEventListener("click", () => clear(result, report(v, null)));
          const pass = typeof v.result.pass === "boolean" ? v.result.pass : null;
          return h(
            "tr",
            {},
            h("td", {}, v.id),
            h("td", {}, v.result.test),
            h("td", {}, v.session_ids.join(", ")),
            h("td", {}, String(v.parameter_set_id)),
            h("td", {}, time(v.created)),
            h("td", {}, mainFigure(v.result)),
            h("td", {}, verdict(pass)),
            h("td", {}, show),
          );
        });
      clear(
        history,
        rows.length
          ? table(
              ["Id", "Test", "Sessions", "Parameter set", "When", "Main figure", "Result", ""],
              rows,
              { id: "history-table" },
            )
          : h("p", { className: "hint" }, "No verification yet."),
      );
    };
    setup.addEventListener("submit", (event) => {
      event.preventDefault();
      busy(start, async () => {
        const kind = test.input.value;
        const limit = mpe.input.value === "" ? null : Number(mpe.input.value);
        const options = {
          id: artefact.input.value.trim(),
          count: Number(countField.input.value),
          diameter: Number(diameter.input.value),
          ball: ball.input.value === "" ? null : Number(ball.input.value),
          length: Number(barLength.input.value),
          seed: Number(seed.input.value) || 0,
        };
        setup.hidden = true;
        guide.hidden = false;
        clear(result);
        const procedure = new Procedure(guide, TESTS[kind].stages(options), {
          title: TESTS[kind].label,
          onAbort: () => {
            guide.hidden = true;
            setup.hidden = false;
          },
          onDone: (sessionIds) =>
            busy(start, async () => {
              const body = { kind, session_ids: sessionIds };
              if (limit !== null && daemon.features.mpe) body.mpe_mm = limit;
              try {
                const record = await post("v1/verifications", body);
                clear(
                  result,
                  report(record, limit),
                  h(
                    "div",
                    { className: "actions no-print" },
                    h(
                      "button",
                      { type: "button", id: "check-print", onclick: () => window.print() },
                      "Print report",
                    ),
                    h(
                      "button",
                      {
                        type: "button",
                        id: "check-again",
                        onclick: () => {
                          clear(result);
                          setup.hidden = false;
                        },
                      },
                      "New check",
                    ),
                  ),
                );
                await refreshHistory();
              } finally {
                guide.hidden = true;
                setup.hidden = false;
              }
            }),
        });
        await procedure.start();
      });
    });
    section.append(
      h("h2", { className: "screen-title" }, "Field check"),
      setup,
      guide,
      result,
      h(
        "article",
        { className: "card wide no-print" },
        h("h3", {}, "Verification history (newest first)"),
        history,
      ),
    );
    onDevice(() => this.paint?.());
    this.refreshHistory = refreshHistory;
    this.paint = () => {
      seed.row.hidden = daemon.device?.mode !== "emulator";
    };
  },
  shown() {
    this.paint?.();
    this.refreshHistory?.().catch((error) => toast(error.message));
  },
};
