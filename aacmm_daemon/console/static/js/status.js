// Status: the link and its counters, the live point and joint angles, the active parameter
// set, and the probe triggers and button changes as they happen. In emulator mode, the
// emulated arm can be posed and triggered from here.

import { get, post } from "./api.js";
import { clear, field, h } from "./dom.js";
import { count, deg, hz, mm, time } from "./format.js";
import { isEmulator, onDevice } from "./state.js";
import * as stream from "./stream.js";
import { busy } from "./ui.js";

const MAX_EVENTS = 25;

function definitions(pairs) {
  return h(
    "dl",
    { className: "pairs" },
    pairs.map(([term, id]) => [h("dt", {}, term), h("dd", { id }, "—")]),
  );
}

function set(id, text) {
  const el = document.getElementById(id);
  if (el) el.textContent = text;
}

function renderDevice(device) {
  if (device.unreachable) return;
  set(
    "st-state",
    device.connected ? `connected (${device.state})` : `NOT connected (${device.state})`,
  );
  set("st-mode", device.mode === "emulator" ? "emulated arm" : "serial");
  set("st-url", device.url ?? "—");
  set("st-serial", device.serial ?? "—");
  set("st-firmware", device.firmware ?? "—");
  set("st-protocol", device.protocol_version ?? "—");
  set("st-frames", count(device.frames_received));
  set("st-crc", count(device.crc_errors));
  set("st-gaps", count(device.sequence_gaps));
  set("st-reconnects", count(device.reconnects));
  set("st-rate", hz(device.frame_rate_hz));
  set("st-active", count(device.active_parameter_set_id));
}

function renderPoint(point) {
  set("pt-x", mm(point.x_mm));
  set("pt-y", mm(point.y_mm));
  set("pt-z", mm(point.z_mm));
  point.q_deg.forEach((q, i) => set(`pt-q${i + 1}`, deg(q)));
  set("pt-seq", count(point.seq));
  set("pt-set", count(point.parameter_set_id));
}

function eventRow(message) {
  const when = new Date((message.host_time || Date.now() / 1000) * 1000).toLocaleTimeString();
  if (message.type === "trigger") {
    const where = message.session_id
      ? `session ${message.session_id}, point ${message.point_id}`
      : "no open session";
    return h(
      "li",
      { className: "event trigger" },
      h("strong", {}, "Probe trigger"),
      ` #${message.event_id} at ${when}: ${mm(message.x_mm)}, ${mm(message.y_mm)}, ${mm(message.z_mm)} — ${where}`,
      message.replayed ? " (replayed after a reconnect)" : "",
    );
  }
  const pressed = [];
  for (let bit = 0; bit < 8; bit += 1) {
    if (message.changed & (1 << bit))
      pressed.push(`button ${bit + 1} ${message.buttons & (1 << bit) ? "pressed" : "released"}`);
  }
  return h(
    "li",
    { className: "event button" },
    h("strong", {}, "Buttons"),
    ` at ${when}: ${pressed.join(", ")}`,
  );
}

async function renderActive(box, id) {
  if (box.dataset.id === String(id)) return;
  box.dataset.id = String(id);
  const record = await get(`v1/parameters/${id}`);
  clear(
    box,
    h(
      "p",
      {},
      `Set ${record.id}, from ${record.source}`,
      record.calibration_id ? ` (calibration ${record.calibration_id})` : "",
      `, created ${time(record.created)}.`,
    ),
    record.notes ? h("p", { className: "hint" }, record.notes) : null,
    h("p", {}, h("a", { href: "#calibration" }, "History and roll back…")),
  );
}

function emulatorPanel() {
  const inputs = [];
  const row = h("div", { className: "joints" });
  for (let i = 1; i <= 6; i += 1) {
    const { row: cell, input } = field(`q${i} (°)`, {
      type: "number",
      step: "any",
      value: "0",
      id: `emu-q${i}`,
    });
    inputs.push(input);
    row.append(cell);
  }
  const move = h("button", { type: "button", id: "emu-move" }, "Move emulated arm");
  move.addEventListener("click", () =>
    busy(move, () =>
      post("v1/emulator/pose", { q_deg: inputs.map((input) => Number(input.value)) }),
    ),
  );
  const trigger = h("button", { type: "button", id: "emu-trigger" }, "Fire probe trigger");
  trigger.addEventListener("click", () => busy(trigger, () => post("v1/emulator/trigger")));
  return h(
    "article",
    { className: "card", id: "emulator-card" },
    h("h2", {}, "Emulated arm"),
    h(
      "p",
      { className: "hint" },
      "No arm attached: the daemon runs an emulated arm. Pose it and press its probe here.",
    ),
    row,
    h("div", { className: "actions" }, move, trigger),
  );
}

export const statusScreen = {
  build(section) {
    const active = h("div", { id: "st-active-set" }, "—");
    const events = h("ol", { id: "events", className: "events", "aria-live": "polite" });
    const emulatorSlot = h("div");
    const streamState = h("span", { id: "stream-state" }, "connecting");
    section.append(
      h("h2", { className: "screen-title" }, "Status"),
      h(
        "div",
        { className: "grid" },
        h(
          "article",
          { className: "card" },
          h("h2", {}, "Link"),
          definitions([
            ["State", "st-state"],
            ["Connected to", "st-mode"],
            ["Device", "st-url"],
            ["Serial number", "st-serial"],
            ["Firmware", "st-firmware"],
            ["Protocol", "st-protocol"],
          ]),
        ),
        h(
          "article",
          { className: "card" },
          h("h2", {}, "Counters"),
          definitions([
            ["Frames received", "st-frames"],
            ["CRC errors", "st-crc"],
            ["Sequence gaps", "st-gaps"],
            ["Reconnects", "st-reconnects"],
            ["Frame rate", "st-rate"],
            ["Active parameter set", "st-active"],
          ]),
        ),
        h(
          "article",
          { className: "card" },
          h("h2", {}, "Live point"),
          h("p", { className: "hint" }, "Stream: ", streamState),
          definitions([
            ["x", "pt-x"],
            ["y", "pt-y"],
            ["z", "pt-z"],
            ["Sequence", "pt-seq"],
            ["Parameter set", "pt-set"],
          ]),
        ),
        h(
          "article",
          { className: "card" },
          h("h2", {}, "Joint angles"),
          definitions([1, 2, 3, 4, 5, 6].map((i) => [`q${i}`, `pt-q${i}`])),
        ),
        h("article", { className: "card" }, h("h2", {}, "Active parameter set"), active),
        h("article", { className: "card wide" }, h("h2", {}, "Triggers and buttons"), events),
      ),
      emulatorSlot,
    );
    let pending = null;
    let lastPointAt = 0;
    stream.on("point", (point) => {
      pending = point;
      lastPointAt = Date.now();
    });
    setInterval(() => {
      if (!stream.isOpen()) return;
      const silent = (Date.now() - lastPointAt) / 1000;
      streamState.textContent = silent < 1 ? "live" : `no point for ${Math.round(silent)} s`;
    }, 1000);
    const paint = () => {
      if (pending) {
        renderPoint(pending);
        pending = null;
      }
      requestAnimationFrame(paint);
    };
    requestAnimationFrame(paint);
    stream.on("state", ({ open }) => {
      streamState.textContent = open ? "live" : "reconnecting…";
    });
    streamState.textContent = stream.isOpen() ? "live" : "connecting";
    const log = (message) => {
      events.prepend(eventRow(message));
      while (events.children.length > MAX_EVENTS) events.lastChild.remove();
    };
    stream.on("trigger", log);
    stream.on("button", log);
    onDevice((device) => {
      renderDevice(device);
      if (device.active_parameter_set_id)
        renderActive(active, device.active_parameter_set_id).catch(() => {});
      if (isEmulator() && !emulatorSlot.firstChild) emulatorSlot.append(emulatorPanel());
    });
  },
};
