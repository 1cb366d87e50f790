// The console's entry point: tabs (hash routing), the link badge, the token button.

import { askToken, forgetToken, token } from "./api.js";
import { byId } from "./dom.js";
import { calibrationScreen } from "./calibration.js";
import { checkScreen } from "./check.js";
import { sessionsScreen } from "./sessions.js";
import { loadFeatures, onDevice, pollDevice } from "./state.js";
import { statusScreen } from "./status.js";
import * as stream from "./stream.js";

const screens = {
  status: statusScreen,
  sessions: sessionsScreen,
  check: checkScreen,
  calibration: calibrationScreen,
};
const built = new Set();

function show() {
  const name = location.hash.slice(1) in screens ? location.hash.slice(1) : "status";
  for (const key of Object.keys(screens)) {
    const section = byId(`screen-${key}`);
    const tab = byId(`tab-${key}`);
    section.hidden = key !== name;
    if (key === name) tab.setAttribute("aria-current", "page");
    else tab.removeAttribute("aria-current");
  }
  const section = byId(`screen-${name}`);
  if (!built.has(name)) {
    built.add(name);
    screens[name].build(section);
  }
  screens[name].shown?.();
  document.title = `${byId(`tab-${name}`).textContent} · aacmm-daemon console`;
}

function badge(device) {
  const el = byId("link-badge");
  if (device.unreachable) {
    el.textContent = "Daemon unreachable";
    el.className = "badge bad";
    return;
  }
  const mode = device.mode === "emulator" ? " (emulated arm)" : "";
  el.textContent = device.connected ? `Arm connected${mode}` : `Arm ${device.state}${mode}`;
  el.className = `badge ${device.connected ? "good" : "bad"}`;
}

function tokenButton() {
  const button = byId("token-button");
  button.textContent = token() ? "Forget API token" : "API token…";
}

async function main() {
  const features = await loadFeatures();
  byId("token-button").addEventListener("click", async () => {
    if (token()) forgetToken();
    else await askToken("Enter the daemon's API token (needed for changes when it has one).");
    tokenButton();
  });
  tokenButton();
  if (features.tokenRequired && !token()) {
    await askToken("This daemon has an API token: changes need it.");
    tokenButton();
  }
  onDevice(badge);
  pollDevice();
  stream.connect();
  window.addEventListener("hashchange", show);
  show();
  document.body.dataset.ready = "true";
}

main();
