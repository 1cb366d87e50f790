// A guided procedure: stages of captures, each stage one session on one artefact. The page says
// what to touch next and how many remain; the points come from the probe button (a trigger
// stored in the open session), from "Capture the current pose", or, on the emulated arm, from
// the poses the daemon plans on the arm's true geometry (POST /v1/emulator/scenario). A guided
// stage shows the pose the daemon's pose guidance suggests next (GET /v1/sessions/{id}/guidance)
// and the predicted workspace error once it is captured; the emulated arm goes there.

import { del, get, post } from "./api.js";
import { clear, field, h } from "./dom.js";
import { mm } from "./format.js";
import { isEmulator } from "./state.js";
import * as stream from "./stream.js";
import { busy } from "./ui.js";

const POLL_MS = 100;
const CAPTURE_TIMEOUT_MS = 15000;

/** A seeded generator (mulberry32): the same seed gives the same poses. */
export function seeded(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

/** `count` poses with every joint in ±150°, away from the ±180° wrap. */
export function randomPoses(seed, count) {
  const random = seeded(seed);
  return Array.from({ length: count }, () =>
    Array.from({ length: 6 }, () => -150 + 300 * random()),
  );
}

async function waitForCount(sessionId, expected) {
  const deadline = Date.now() + CAPTURE_TIMEOUT_MS;
  for (;;) {
    const session = await get(`v1/sessions/${sessionId}`);
    if (session.point_count >= expected) return session;
    if (Date.now() > deadline)
      throw new Error(`session ${sessionId} did not receive the point in time`);
    await new Promise((resolve) => setTimeout(resolve, POLL_MS));
  }
}

export class Procedure {
  /**
   * stages: [{label, session: {name, kind, artefact}, count, instruction(i, count) -> text,
   *           scenario (emulator plan body) | poses (emulator poses), reference: bool,
   *           guided: bool (suggest each next pose)}]
   */
  constructor(container, stages, { title, onDone, onAbort }) {
    this.container = container;
    this.stages = stages;
    this.title = title;
    this.onDone = onDone;
    this.onAbort = onAbort;
    this.index = 0;
    this.sessionIds = [];
    this.session = null;
    this.plan = null;
    this.chain = Promise.resolve();
    const stopTriggers = stream.on("trigger", (message) => {
      if (this.session && message.session_id === this.session.id) this.refresh().catch(() => {});
    });
    // Triggers while the stream was down are stored all the same: count again on reconnect.
    const stopState = stream.on("state", ({ open }) => {
      if (open && this.session) this.refresh().catch(() => {});
    });
    const stopPoints = stream.on("point", (point) => this.showOffset(point.q_deg));
    this.stopListening = () => {
      stopTriggers();
      stopState();
      stopPoints();
    };
  }

  /** An element id of this guide: `<container id>-<name>`. */
  id(name) {
    return `${this.container.id}-${name}`;
  }

  get total() {
    return this.stages.reduce((sum, stage) => sum + stage.count, 0);
  }

  get doneBefore() {
    return this.stages.slice(0, this.index).reduce((sum, stage) => sum + stage.count, 0);
  }

  async start() {
    await this.openStage();
  }

  /** Plan the stage on the emulated arm (when there is one), then open its session. On the
   * emulator the session records the artefact the plan simulates (e.g. the ball diameter the
   * poses were solved for), so the figures describe the arm and not a mismatch of sizes. */
  async openStage() {
    const stage = this.stages[this.index];
    let session = stage.session;
    this.plan = null;
    if (isEmulator() && stage.scenario) {
      const plan = await post("v1/emulator/scenario", stage.scenario);
      this.plan = plan.poses.map((p) => p.q_deg);
      session = { ...session, artefact: plan.artefact };
    } else if (isEmulator() && stage.poses) {
      this.plan = stage.poses;
    }
    this.session = await post("v1/sessions", session);
    this.sessionIds.push(this.session.id);
    await this.suggest();
    this.render();
  }

  /** In a guided stage, the pose that most lowers the predicted workspace error, with that
   * error once captured and now; a refusal is shown instead, and the stage goes on without. */
  async suggest() {
    this.suggestion = null;
    this.suggestionError = null;
    if (!this.stages[this.index].guided) return;
    try {
      const found = await get(`v1/sessions/${this.session.id}/guidance?count=1`);
      this.suggestion = { ...found.suggestions[0], now: found.predicted_error_mm };
    } catch (error) {
      this.suggestionError = error.message;
    }
  }

  /** Where the emulated arm goes next: the suggested pose in a guided stage, else the plan's. */
  nextPose() {
    if (this.stages[this.index].guided && this.suggestion) return this.suggestion.q_deg;
    return this.plan[this.session.point_count];
  }

  /** Re-read the session and move on when its stage is full; one at a time, in order. */
  refresh() {
    const run = this.chain.then(() => this.advance());
    this.chain = run.catch(() => {});
    return run;
  }

  async advance() {
    if (!this.session) return;
    this.session = await get(`v1/sessions/${this.session.id}`);
    const stage = this.stages[this.index];
    if (this.session.point_count >= stage.count) {
      await post(`v1/sessions/${this.session.id}/close`);
      this.index += 1;
      if (this.index >= this.stages.length) {
        this.finish();
        return;
      }
      await this.openStage();
      return;
    }
    await this.suggest();
    this.render();
  }

  finish() {
    this.stopListening();
    this.session = null;
    clear(
      this.container,
      h(
        "p",
        { className: "guide-step", id: this.id("step"), role: "status" },
        "All points captured. Computing…",
      ),
    );
    this.onDone(this.sessionIds);
  }

  abort() {
    this.stopListening();
    if (this.session) post(`v1/sessions/${this.session.id}/close`).catch(() => {});
    this.session = null;
    this.onAbort?.();
  }

  referenceInputs() {
    return ["x", "y", "z"].map((axis) =>
      field(`Reference ${axis} (mm)`, { type: "number", step: "any", id: this.id(`ref-${axis}`) }),
    );
  }

  async capture(referenceMm) {
    const body = referenceMm ? { reference_mm: referenceMm } : undefined;
    await post(`v1/sessions/${this.session.id}/points`, body);
    await this.refresh();
  }

  /** Emulated arm: move to the next planned pose and record it, as a technician would. */
  async emulatedStep() {
    const stage = this.stages[this.index];
    const q = this.nextPose();
    const expected = this.session.point_count + 1;
    const arrived = stream.nextPointAt(q);
    await post("v1/emulator/pose", { q_deg: q });
    if (stage.reference) {
      await arrived;
      const truth = await get("v1/emulator/truth");
      const point = await post(`v1/sessions/${this.session.id}/points`, {
        reference_mm: [truth.x_mm, truth.y_mm, truth.z_mm],
      });
      const spread = Math.max(
        ...point.q_deg.map((v, i) => Math.abs(((v - q[i] + 540) % 360) - 180)),
      );
      if (spread > 1e-3) {
        await del(`v1/sessions/${this.session.id}/points/${point.id}`);
        throw new Error("the captured point was not at the planned pose; press again");
      }
    } else {
      arrived.catch(() => {});
      await post("v1/emulator/trigger");
      await waitForCount(this.session.id, expected);
    }
    await this.refresh();
  }

  async emulatedRun() {
    this.running = true;
    try {
      while (this.session && this.running) await this.emulatedStep();
    } finally {
      this.running = false;
    }
  }

  async undo() {
    const { points } = await get(`v1/sessions/${this.session.id}/points`);
    if (!points.length) return;
    await del(`v1/sessions/${this.session.id}/points/${points[points.length - 1].id}`);
    await this.refresh();
  }

  /** How far each joint of the live pose still has to turn to the suggested one (signed, the
   * shorter way round), so a technician sees which joint to move and which way. */
  showOffset(q) {
    const shown = document.getElementById(this.id("suggested-offset"));
    if (!shown || !this.suggestion) return;
    const turns = q.map((v, i) => ((this.suggestion.q_deg[i] - v + 540) % 360) - 180);
    const text = turns.map((t, i) => `J${i + 1} ${t >= 0 ? "+" : "−"}${Math.abs(t).toFixed(1)}°`);
    shown.textContent = `Still to turn: ${text.join("   ")}`;
  }

  suggestionView() {
    if (!this.stages[this.index].guided) return null;
    if (!this.suggestion)
      return h(
        "p",
        { className: "hint", id: this.id("suggestion") },
        `No suggested pose: ${this.suggestionError}`,
      );
    const { q_deg: q, predicted_error_mm: then, now } = this.suggestion;
    const current = now
      ? `rms ${mm(now.rms)}, max ${mm(now.max)}`
      : "not yet predictable (too few poses)";
    return h(
      "div",
      { className: "suggestion", id: this.id("suggestion") },
      h(
        "p",
        {},
        "Suggested next pose, the one that most lowers the predicted error over the workspace:",
      ),
      h(
        "p",
        { className: "pose", id: this.id("suggested-q") },
        q.map((v, i) => `J${i + 1} ${v.toFixed(1)}°`).join("   "),
      ),
      h("p", { id: this.id("suggested-offset") }),
      h(
        "p",
        { id: this.id("suggested-error") },
        `Predicted error over the workspace once it is captured: rms ${mm(then.rms)}, max ${mm(then.max)}; now: ${current}.`,
      ),
    );
  }

  /** Draw the stage, unless what it shows is what is drawn already: a trigger on the stream and
   * the capture that caused it both refresh, and drawing twice would replace the buttons under
   * a click and clear a reference being typed in. */
  render() {
    const shows = JSON.stringify([
      this.session.id,
      this.session.point_count,
      this.suggestion?.q_deg ?? null,
      this.suggestionError,
    ]);
    if (shows === this.drawn) return;
    this.drawn = shows;
    const stage = this.stages[this.index];
    const n = this.session.point_count;
    const overall = this.doneBefore + n;
    const buttons = [];
    const refs = stage.reference ? this.referenceInputs() : [];
    const capture = h(
      "button",
      { type: "button", id: this.id("capture"), className: "primary" },
      stage.reference ? "Capture with this reference" : "Capture the current pose",
    );
    capture.addEventListener("click", () =>
      busy(capture, () => {
        const reference = refs.length ? refs.map((f) => Number(f.input.value)) : undefined;
        if (reference && refs.some((f) => f.input.value === ""))
          throw new Error("enter the reference x, y and z in mm");
        return this.capture(reference);
      }),
    );
    buttons.push(capture);
    if (this.plan) {
      const step = h(
        "button",
        { type: "button", id: this.id("emulate-step") },
        "Emulator: next pose",
      );
      step.addEventListener("click", () => busy(step, () => this.emulatedStep()));
      const all = h(
        "button",
        { type: "button", id: this.id("emulate-all") },
        "Emulator: all remaining poses",
      );
      all.addEventListener("click", () => busy(all, () => this.emulatedRun()));
      buttons.push(step, all);
    }
    const undo = h(
      "button",
      { type: "button", id: this.id("undo"), disabled: n === 0 },
      "Delete the last point",
    );
    undo.addEventListener("click", () => busy(undo, () => this.undo()));
    const abort = h(
      "button",
      { type: "button", id: this.id("abort"), className: "danger" },
      "Abort",
    );
    abort.addEventListener("click", () => this.abort());
    buttons.push(undo, abort);
    clear(
      this.container,
      h("h3", {}, this.title),
      h(
        "p",
        { className: "stage" },
        `Stage ${this.index + 1} of ${this.stages.length}: ${stage.label} — session ${this.session.id}`,
      ),
      h(
        "p",
        { className: "guide-step", id: this.id("step"), role: "status", "aria-live": "polite" },
        stage.instruction(n, stage.count),
      ),
      h(
        "p",
        { id: this.id("count") },
        `Point ${Math.min(n + 1, stage.count)} of ${stage.count} in this stage; ${overall} of ${this.total} captured in all.`,
      ),
      h("label", { for: this.id("progress") }, "Progress"),
      h(
        "progress",
        { id: this.id("progress"), max: this.total, value: overall },
        `${overall} of ${this.total}`,
      ),
      h(
        "p",
        { className: "hint" },
        "Press the probe button on the arm to record a point (it goes to this open session), or use the buttons below.",
      ),
      this.suggestionView(),
      refs.length
        ? h(
            "div",
            { className: "inline" },
            refs.map((f) => f.row),
          )
        : null,
      h("div", { className: "actions" }, buttons),
      this.plan
        ? h(
            "p",
            { className: "hint" },
            stage.guided
              ? "Emulated arm: each press moves the arm to the suggested pose and records the point."
              : "Emulated arm: the daemon planned these poses on the arm's true geometry; each press moves the arm and records the point.",
          )
        : null,
    );
  }
}
