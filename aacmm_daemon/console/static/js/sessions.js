// Sessions: the list, a new session (kind and artefact), open one to see its points, capture,
// delete a point, close the session, export its points.

import { del, get, post } from "./api.js";
import { clear, field, h, select, table } from "./dom.js";
import { count, deg, mm, time } from "./format.js";
import * as stream from "./stream.js";
import { busy, confirmAction, toast } from "./ui.js";

export const KINDS = [
  ["free", "free (any points)"],
  ["reference", "reference (points with reference coordinates)"],
  ["cone", "cone (one seat, many articulations)"],
  ["spat", "spat (cone for the articulation test)"],
  ["length_bar", "length bar (a seat at each end)"],
  ["sphere", "sphere (calibrated sphere)"],
  ["location", "location (one articulation of L_Dia)"],
];

export function artefactSummary(session) {
  const a = session.artefact;
  if (!a) return "—";
  const parts = [a.id ?? ""];
  if (a.length_mm !== undefined) parts.push(`length ${mm(a.length_mm)}`);
  if (a.diameter_mm !== undefined)
    parts.push(`Ø ${mm(a.diameter_mm)}, ball Ø ${mm(a.ball_diameter_mm)}`);
  return parts.filter(Boolean).join(", ");
}

function artefactFields(kind) {
  if (kind === "free") return [];
  if (kind === "reference")
    return [field("Reference instrument (optional)", { id: "ns-artefact-id", value: "" })];
  const id = field("Artefact id", {
    id: "ns-artefact-id",
    value:
      kind === "length_bar"
        ? "bar-600"
        : kind.startsWith("s") || kind === "location"
          ? "S1"
          : "cone-A",
  });
  const rows = [id];
  if (kind === "length_bar")
    rows.push(
      field("Calibrated length (mm)", {
        id: "ns-length",
        type: "number",
        step: "any",
        value: "600",
        min: "0",
      }),
    );
  if (kind === "sphere" || kind === "location") {
    rows.push(
      field("Sphere diameter (mm)", {
        id: "ns-diameter",
        type: "number",
        step: "any",
        value: "25.4",
        min: "0",
      }),
    );
    rows.push(
      field("Probe ball diameter (mm)", {
        id: "ns-ball",
        type: "number",
        step: "any",
        placeholder: "active probe's",
      }),
    );
  }
  return rows;
}

function readArtefact(kind) {
  if (kind === "free") return undefined;
  if (kind === "reference") {
    const instrument = document.getElementById("ns-artefact-id").value.trim();
    return instrument ? { id: instrument } : undefined;
  }
  const artefact = { id: document.getElementById("ns-artefact-id").value.trim() };
  if (kind === "length_bar")
    artefact.length_mm = Number(document.getElementById("ns-length").value);
  if (kind === "sphere" || kind === "location") {
    artefact.diameter_mm = Number(document.getElementById("ns-diameter").value);
    const ball = document.getElementById("ns-ball").value;
    if (ball !== "") artefact.ball_diameter_mm = Number(ball);
  }
  return artefact;
}

function pointsTable(session, points, reload) {
  const rows = points.map((p) => {
    const remove = h(
      "button",
      { type: "button", className: "danger small", "aria-label": `Delete point ${p.id}` },
      "Delete",
    );
    remove.addEventListener("click", async () => {
      if (
        !(await confirmAction(
          `Delete point ${p.id} of session ${session.id}? Its id is never reused.`,
          "Delete point",
        ))
      )
        return;
      await busy(remove, async () => {
        await del(`v1/sessions/${session.id}/points/${p.id}`);
        await reload();
      });
    });
    return h(
      "tr",
      { dataset: { pointId: p.id } },
      h("td", {}, p.id),
      h("td", {}, p.source),
      h("td", { className: "num" }, mm(p.x_mm)),
      h("td", { className: "num" }, mm(p.y_mm)),
      h("td", { className: "num" }, mm(p.z_mm)),
      h("td", { className: "num small" }, p.q_deg.map((q) => deg(q, 3)).join(" ")),
      h(
        "td",
        { className: "num" },
        p.reference_mm ? p.reference_mm.map((v) => mm(v)).join(", ") : "—",
      ),
      h("td", {}, p.note ?? ""),
      h("td", {}, remove),
    );
  });
  return table(
    ["Point", "Source", "x", "y", "z", "Joint angles q1…q6", "Reference", "Note", ""],
    rows,
    { className: "points", id: "points-table" },
  );
}

async function openSession(panel, id, refreshList) {
  const reload = async () => {
    await refreshList();
    const [session, list] = await Promise.all([
      get(`v1/sessions/${id}`),
      get(`v1/sessions/${id}/points`),
    ]);
    const referenced = session.kind === "reference" || session.kind === "free";
    const refs = referenced
      ? ["x", "y", "z"].map((axis) =>
          field(`Reference ${axis} (mm)`, {
            type: "number",
            step: "any",
            id: `capture-ref-${axis}`,
          }),
        )
      : [];
    const capture = h(
      "button",
      { type: "button", id: "capture-now", disabled: session.closed },
      "Capture the current pose",
    );
    capture.addEventListener("click", () =>
      busy(capture, async () => {
        const given = refs.filter((f) => f.input.value !== "");
        if (given.length && given.length < 3)
          throw new Error("give all three reference coordinates, or none");
        await post(
          `v1/sessions/${id}/points`,
          given.length ? { reference_mm: refs.map((f) => Number(f.input.value)) } : undefined,
        );
        await reload();
      }),
    );
    const close = h(
      "button",
      { type: "button", id: "close-session", disabled: session.closed },
      "Close session",
    );
    close.addEventListener("click", () =>
      busy(close, async () => {
        await post(`v1/sessions/${id}/close`);
        await reload();
      }),
    );
    const base = `v1/sessions/${id}/points`;
    clear(
      panel,
      h("h3", { id: "session-title" }, `Session ${session.id}: ${session.name}`),
      h(
        "p",
        {},
        `${session.kind}; ${artefactSummary(session)}; ${session.point_count} points; `,
        session.closed
          ? `closed ${time(session.closed_at)}`
          : "open — probe triggers are stored here while it is the newest open session",
      ),
      refs.length && !session.closed
        ? h(
            "div",
            { className: "inline" },
            refs.map((f) => f.row),
            h(
              "span",
              { className: "hint" },
              "optional: where a reference instrument sees the probe tip",
            ),
          )
        : null,
      h(
        "div",
        { className: "actions" },
        capture,
        close,
        h(
          "span",
          { className: "exports" },
          "Export: ",
          h("a", { href: `${base}?format=json`, download: `session-${id}.json` }, "JSON"),
          " · ",
          h("a", { href: `${base}?format=csv`, download: `session-${id}.csv` }, "CSV"),
          " · ",
          h("a", { href: `${base}?format=ply`, download: `session-${id}.ply` }, "PLY"),
        ),
      ),
      list.points.length
        ? pointsTable(session, list.points, reload)
        : h("p", { className: "hint" }, "No points yet."),
    );
  };
  panel.dataset.session = String(id);
  await reload();
  return reload;
}

export const sessionsScreen = {
  build(section) {
    const listBox = h("div", { id: "sessions-list" });
    const detail = h(
      "div",
      { id: "session-detail", className: "card wide" },
      h("p", { className: "hint" }, "Open a session to see its points."),
    );
    const name = field("Name", { id: "ns-name", required: true, value: "" });
    const kind = select("Kind", KINDS, { id: "ns-kind" });
    const artefactBox = h("div", { className: "inline" });
    const paintArtefact = () =>
      clear(
        artefactBox,
        artefactFields(kind.input.value).map((f) => f.row),
      );
    kind.input.addEventListener("change", paintArtefact);
    paintArtefact();
    let reloadDetail = null;
    const refresh = async () => {
      const { sessions } = await get("v1/sessions");
      const rows = sessions
        .slice()
        .reverse()
        .map((s) => {
          const open = h(
            "button",
            { type: "button", className: "small", "aria-label": `Open session ${s.id}` },
            "Open",
          );
          open.addEventListener("click", () =>
            busy(open, async () => {
              reloadDetail = await openSession(detail, s.id, refresh);
            }),
          );
          return h(
            "tr",
            {},
            h("td", {}, s.id),
            h("td", {}, s.name),
            h("td", {}, s.kind),
            h("td", {}, artefactSummary(s)),
            h("td", { className: "num" }, count(s.point_count)),
            h("td", {}, s.closed ? "closed" : "open"),
            h("td", {}, time(s.created)),
            h("td", {}, open),
          );
        });
      clear(
        listBox,
        rows.length
          ? table(["Id", "Name", "Kind", "Artefact", "Points", "State", "Created", ""], rows, {
              id: "sessions-table",
            })
          : h("p", { className: "hint" }, "No sessions yet."),
      );
    };
    const create = h(
      "button",
      { type: "submit", className: "primary", id: "ns-create" },
      "Create session",
    );
    const form = h(
      "form",
      { className: "card wide", id: "new-session" },
      h("h3", {}, "New session"),
      h("div", { className: "inline" }, name.row, kind.row),
      artefactBox,
      h("div", { className: "actions" }, create),
    );
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      busy(create, async () => {
        const body = { name: name.input.value.trim() || "session", kind: kind.input.value };
        const artefact = readArtefact(body.kind);
        if (artefact) body.artefact = artefact;
        const session = await post("v1/sessions", body);
        toast(`Session ${session.id} created; it is open.`, "info");
        await refresh();
        reloadDetail = await openSession(detail, session.id, refresh);
      });
    });
    stream.on("trigger", (message) => {
      if (!section.hidden && reloadDetail && String(message.session_id) === detail.dataset.session)
        reloadDetail().catch(() => {});
    });
    section.append(
      h("h2", { className: "screen-title" }, "Sessions"),
      form,
      h("article", { className: "card wide" }, h("h3", {}, "All sessions (newest first)"), listBox),
      detail,
    );
    this.refresh = refresh;
  },
  shown() {
    this.refresh?.().catch((error) => toast(error.message));
  },
};
