// Guided calibration: the reference-point procedure (a laser tracker or CMM gives each
// point's coordinates) or the on-site artefact procedure (cones in many articulations and a
// length bar). Then the report, activation with confirmation, and roll back from the history.

import { ApiError, get, post } from "./api.js";
import { clear, field, h, select, table } from "./dom.js";
import { mm, time } from "./format.js";
import { Procedure, randomPoses } from "./guide.js";
import { jointRangesCard } from "./ranges.js";
import { calibrationReport, referenceResiduals } from "./report.js";
import { daemon, onDevice, refreshDevice } from "./state.js";
import { busy, confirmAction, toast } from "./ui.js";

const CONES_MM = [
  [600, -300, 0],
  [900, 0, 0],
  [600, 350, 100],
  [400, 0, 300],
];
const BARS = [
  [
    [700, 0, 50],
    [0, 1, 0],
  ],
  [
    [650, 0, 250],
    [1, 0, 0],
  ],
];

/** The calibration poses follow the daemon's pose guidance; the validation poses are spread at
 * random, so that they judge the calibration where it was not designed to be good. */
function referenceStages(o) {
  const stage = (label, name, count, seed, guided) => ({
    label,
    session: { name, kind: "reference", artefact: { id: o.instrument } },
    count,
    reference: true,
    guided,
    instruction: (n, c) =>
      guided
        ? `Move the arm to the suggested pose below (or as near as it goes), hold the probe still, read the reference instrument and capture. Pose ${n + 1} of ${c}.`
        : `Move the arm to a new pose spread over the working volume, hold the probe still, read the reference instrument and capture. Pose ${n + 1} of ${c}.`,
    poses: randomPoses(seed, count),
  });
  return [
    stage("calibration poses", "calibration references", o.poses, o.seed, true),
    ...(o.validation > 0
      ? [stage("validation poses", "validation references", o.validation, o.seed + 1, false)]
      : []),
  ];
}

function artefactStages(o) {
  const letters = "ABCD";
  const cones = Array.from({ length: o.cones }, (_, i) => ({
    label: `cone ${letters[i]}`,
    session: { name: `cone ${letters[i]}`, kind: "cone", artefact: { id: `cone-${letters[i]}` } },
    count: o.articulations,
    instruction: (n, c) =>
      `Seat the probe in cone ${letters[i]} with the arm in a new articulation (elbow and wrist turned), then press the probe button. Articulation ${n + 1} of ${c}.`,
    scenario: {
      kind: "cone",
      id: `cone-${letters[i]}`,
      position_mm: CONES_MM[i],
      count: o.articulations,
      seed: o.seed + i,
    },
  }));
  const bars = Array.from({ length: o.placements }, (_, i) => ({
    label: `bar placement ${i + 1}`,
    session: {
      name: `bar placement ${i + 1}`,
      kind: "length_bar",
      artefact: { id: "bar", length_mm: o.length },
    },
    count: 2 * o.touches,
    instruction: (n, c) =>
      n < c / 2
        ? `Place the ${mm(o.length, 3)} bar in placement ${i + 1}. Seat the probe in its FIRST end, a new articulation each time. Touch ${n + 1} of ${c / 2}.`
        : `Now the SECOND end of the bar, placement ${i + 1}. Touch ${n + 1 - c / 2} of ${c / 2}.`,
    scenario: {
      kind: "length_bar",
      id: "bar",
      center_mm: BARS[i % BARS.length][0],
      direction: BARS[i % BARS.length][1],
      length_mm: o.length,
      touches: o.touches,
      seed: o.seed + 10 + i,
    },
  }));
  return [...cones, ...bars];
}

async function activate(report, after) {
  const ok = await confirmAction(
    `Activate parameter set ${report.parameter_set_id} from calibration ${report.id}? Live points are compensated with it at once; the current set stays in the history for a roll back.`,
    "Activate",
  );
  if (!ok) return;
  try {
    await post(`v1/calibrations/${report.id}/activate`);
  } catch (error) {
    if (!(error instanceof ApiError) || error.status !== 409) throw error;
    const p = error.problem;
    const again = await confirmAction(
      `${error.message} (candidate rms ${mm(p.candidate_rms_mm)}, active rms ${mm(p.active_rms_mm)}). Activate it anyway?`,
      "Activate anyway",
    );
    if (!again) return;
    await post(`v1/calibrations/${report.id}/activate?force=true`);
  }
  toast(`Parameter set ${report.parameter_set_id} is active.`, "info");
  await refreshDevice();
  await after();
}

export const calibrationScreen = {
  build(section) {
    const setup = h("form", { className: "card wide", id: "calib-setup" });
    const guide = h("div", { className: "card wide", id: "calib-guide", hidden: true });
    const reportBox = h("article", {
      className: "card wide report",
      id: "calib-report",
      hidden: true,
    });
    const historyBox = h("div", { id: "param-history" });
    const calibrationsBox = h("div", { id: "calib-list" });
    const procedure = select(
      "Procedure",
      [
        ["artefact", "On site: cones and a length bar (no reference instrument)"],
        ["reference", "Reference points from a laser tracker or CMM"],
      ],
      { id: "calib-procedure" },
    );
    const f = {
      cones: field("Cones", { id: "calib-cones", type: "number", min: "1", max: "4", value: "4" }),
      articulations: field("Articulations per cone", {
        id: "calib-articulations",
        type: "number",
        min: "3",
        value: "12",
      }),
      length: field("Bar length (mm)", {
        id: "calib-length",
        type: "number",
        step: "any",
        value: "600",
      }),
      placements: field("Bar placements", {
        id: "calib-placements",
        type: "number",
        min: "1",
        max: "2",
        value: "2",
      }),
      touches: field("Touches per bar end", {
        id: "calib-touches",
        type: "number",
        min: "1",
        value: "6",
      }),
      poses: field("Calibration poses", {
        id: "calib-poses",
        type: "number",
        min: "10",
        value: "50",
      }),
      validation: field("Validation poses", {
        id: "calib-validation",
        type: "number",
        min: "0",
        value: "20",
      }),
      instrument: field("Reference instrument", { id: "calib-instrument", value: "tracker" }),
      seed: field("Emulator seed", { id: "calib-seed", type: "number", step: "1", value: "1" }),
    };
    const artefactOnly = ["cones", "articulations", "length", "placements", "touches"];
    const referenceOnly = ["poses", "validation", "instrument"];
    const paint = () => {
      const artefact = procedure.input.value === "artefact";
      for (const key of artefactOnly) f[key].row.hidden = !artefact;
      for (const key of referenceOnly) f[key].row.hidden = artefact;
      f.seed.row.hidden = daemon.device?.mode !== "emulator";
    };
    procedure.input.addEventListener("change", paint);
    const start = h("button", { type: "submit", className: "primary", id: "calib-start" }, "Start");
    clear(
      setup,
      h("h3", {}, "Guided calibration"),
      h(
        "p",
        {},
        "Choose the procedure; the page says what to capture next and how many remain, then calibrates and shows the report. Nothing changes until you activate the result.",
      ),
      h("div", { className: "inline" }, procedure.row),
      h(
        "div",
        { className: "inline" },
        Object.values(f).map((x) => x.row),
      ),
      h("div", { className: "actions" }, start),
    );
    paint();

    const showReport = async (report) => {
      const active = await get("v1/parameters/active");
      const computed = Array.isArray(report.points) ? null : await referenceResiduals(report, get);
      const activateButton = h(
        "button",
        {
          type: "button",
          className: "primary",
          id: "calib-activate",
          disabled: active.id === report.parameter_set_id,
        },
        active.id === report.parameter_set_id
          ? "This set is active"
          : `Activate parameter set ${report.parameter_set_id}…`,
      );
      activateButton.addEventListener("click", () =>
        busy(activateButton, () =>
          activate(report, async () => {
            await showReport(report);
            await refreshHistory();
          }),
        ),
      );
      clear(
        reportBox,
        calibrationReport(report, active, computed),
        h(
          "div",
          { className: "actions no-print" },
          activateButton,
          h("button", { type: "button", onclick: () => window.print() }, "Print report"),
        ),
      );
      reportBox.hidden = false;
    };

    // The joint ranges shown are the active set's, so they are read again with the history.
    const refreshHistory = async () => {
      const [{ active_id: activeId, parameter_sets: sets }, { calibrations }] = await Promise.all([
        get("v1/parameters"),
        get("v1/calibrations"),
        ranges.refresh(),
      ]);
      const rows = sets
        .slice()
        .reverse()
        .map((s) => {
          const cell = h("td", {});
          if (s.id === activeId) {
            cell.append(h("strong", { className: "active-mark" }, "● active"));
          } else {
            const button = h(
              "button",
              { type: "button", className: "small", id: `param-activate-${s.id}` },
              "Activate (roll back)…",
            );
            button.addEventListener("click", () =>
              busy(button, async () => {
                if (
                  !(await confirmAction(
                    `Make parameter set ${s.id} (${s.source}) the active one? Live points are compensated with it at once.`,
                    "Activate",
                  ))
                )
                  return;
                await post(`v1/parameters/${s.id}/activate`);
                toast(`Parameter set ${s.id} is active.`, "info");
                await refreshDevice();
                await refreshHistory();
              }),
            );
            cell.append(button);
          }
          return h(
            "tr",
            { dataset: { set: s.id } },
            h("td", {}, s.id),
            h("td", {}, s.source),
            h("td", {}, s.calibration_id ?? "—"),
            h("td", {}, time(s.created)),
            h("td", {}, s.notes),
            cell,
          );
        });
      clear(
        historyBox,
        table(["Set", "Source", "Calibration", "Created", "Notes", ""], rows, {
          id: "param-history-table",
        }),
      );
      const calRows = calibrations
        .slice()
        .reverse()
        .map((c) => {
          const show = h(
            "button",
            { type: "button", className: "small", "aria-label": `Show calibration ${c.id}` },
            "Show report",
          );
          show.addEventListener("click", () => busy(show, () => showReport(c)));
          const after = c.validation?.after ?? c.residuals.after;
          return h(
            "tr",
            {},
            h("td", {}, c.id),
            h("td", {}, c.session_ids.join(", ")),
            h("td", {}, c.parameter_set_id ?? "—"),
            h("td", {}, `${c.rank} of ${c.parameter_count}`),
            h("td", { className: "num" }, mm(after.distance.rms_mm)),
            h("td", {}, time(c.created)),
            h("td", {}, show),
          );
        });
      clear(
        calibrationsBox,
        calRows.length
          ? table(
              ["Calibration", "Sessions", "Candidate set", "Rank", "rms after", "Created", ""],
              calRows,
              { id: "calib-table" },
            )
          : h("p", { className: "hint" }, "No calibration yet."),
      );
    };

    const ranges = jointRangesCard({ onSaved: refreshHistory });

    setup.addEventListener("submit", (event) => {
      event.preventDefault();
      busy(start, async () => {
        const o = Object.fromEntries(
          Object.entries(f).map(([k, x]) => [
            k,
            x.input.type === "number" ? Number(x.input.value) : x.input.value.trim(),
          ]),
        );
        const reference = procedure.input.value === "reference";
        const stages = reference ? referenceStages(o) : artefactStages(o);
        setup.hidden = true;
        guide.hidden = false;
        reportBox.hidden = true;
        const run = new Procedure(guide, stages, {
          title: reference ? "Reference-point calibration" : "On-site calibration with artefacts",
          onAbort: () => {
            guide.hidden = true;
            setup.hidden = false;
          },
          onDone: (ids) =>
            busy(start, async () => {
              const body = reference
                ? {
                    session_id: ids[0],
                    ...(ids.length > 1 ? { validation_session_id: ids[1] } : {}),
                  }
                : { session_ids: ids };
              try {
                const report = await post("v1/calibrations", body);
                await showReport(report);
                await refreshHistory();
              } finally {
                guide.hidden = true;
                setup.hidden = false;
              }
            }),
        });
        await run.start();
      });
    });
    section.append(
      h("h2", { className: "screen-title" }, "Calibration"),
      setup,
      guide,
      reportBox,
      ranges.element,
      h(
        "article",
        { className: "card wide no-print" },
        h("h3", {}, "Parameter sets (newest first)"),
        historyBox,
      ),
      h(
        "article",
        { className: "card wide no-print" },
        h("h3", {}, "Calibrations (newest first)"),
        calibrationsBox,
      ),
    );
    onDevice(() => this.paint?.());
    this.refreshHistory = refreshHistory;
    this.paint = paint;
  },
  shown() {
    this.paint?.();
    this.refreshHistory?.().catch((error) => toast(error.message));
  },
};
