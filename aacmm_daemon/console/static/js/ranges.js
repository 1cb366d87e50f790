// The arm's joint ranges (its stops), as the active parameter set states them: pose guidance,
// the predicted error and the warnings keep to them. Saving stores the active geometry with
// the ranges typed in as a new parameter set and activates it; the history keeps the old one.

import { get, post } from "./api.js";
import { clear, h, table } from "./dom.js";
import { refreshDevice } from "./state.js";
import { busy, confirmAction, toast } from "./ui.js";

const JOINTS = 6;
const FULL_TURN = [-180, 180];

/** The card, and `refresh` to show the active set's ranges again; `onSaved` after a save. */
export function jointRangesCard({ onSaved }) {
  const card = h("form", { className: "card wide no-print", id: "ranges" });
  const inputs = Array.from({ length: JOINTS }, (_, j) =>
    ["from", "to"].map((end) =>
      h("input", {
        type: "number",
        step: "any",
        min: "-360",
        max: "360",
        id: `ranges-${j + 1}-${end}`,
        "aria-label": `Joint ${j + 1}: ${end} (°)`,
      }),
    ),
  );
  const note = h("p", { className: "hint", id: "ranges-note" });
  const save = h(
    "button",
    { type: "submit", id: "ranges-save" },
    "Save as a new parameter set and activate…",
  );
  let activeId = null;

  async function refresh() {
    const active = await get("v1/parameters/active");
    const stated = active.parameters.joint_ranges_deg;
    const ranges = stated ?? Array(JOINTS).fill(FULL_TURN);
    inputs.forEach((pair, j) =>
      pair.forEach((input, end) => {
        input.value = String(ranges[j][end]);
      }),
    );
    activeId = active.id;
    note.textContent = stated
      ? `As the active parameter set ${active.id} states them.`
      : `The active parameter set ${active.id} states none: every joint over a full turn.`;
  }

  card.addEventListener("submit", (event) => {
    event.preventDefault();
    busy(save, async () => {
      if (inputs.flat().some((input) => input.value.trim() === ""))
        throw new Error("enter both ends of every joint's range, in degrees");
      const ranges = inputs.map((pair) => pair.map((input) => Number(input.value)));
      const question = `Store the geometry of parameter set ${activeId} with these joint ranges as a new parameter set and make it the active one?`;
      if (!(await confirmAction(question, "Save and activate"))) return;
      const { id, parameters } = await get("v1/parameters/active");
      const created = await post("v1/parameters", {
        ...parameters,
        joint_ranges_deg: ranges,
        notes: `the joint ranges of the arm, on the geometry of set ${id}`,
      });
      await post(`v1/parameters/${created.id}/activate`);
      toast(`Parameter set ${created.id}, with these joint ranges, is active.`, "info");
      await refreshDevice();
      await onSaved();
    });
  });

  const rows = inputs.map((pair, j) =>
    h(
      "tr",
      {},
      h("td", {}, `Joint ${j + 1}`),
      pair.map((input) => h("td", {}, input)),
    ),
  );
  clear(
    card,
    h("h3", {}, "The arm's joint ranges"),
    h(
      "p",
      {},
      "Pose guidance, the predicted error and the warnings keep to these. State the stops from the arm's data sheet, so that no suggested pose is out of its reach.",
    ),
    table(["Joint", "From (°)", "To (°)"], rows, { id: "ranges-table" }),
    note,
    h("div", { className: "actions" }, save),
  );
  return { element: card, refresh };
}
