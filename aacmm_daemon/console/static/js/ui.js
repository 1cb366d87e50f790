// Page-wide pieces: the confirmation dialog, the error toast, a busy button.

import { byId } from "./dom.js";

export function confirmAction(text, okLabel = "Confirm") {
  const dialog = byId("confirm-dialog");
  byId("confirm-text").textContent = text;
  byId("confirm-ok").textContent = okLabel;
  return new Promise((resolve) => {
    dialog.addEventListener("close", () => resolve(dialog.returnValue === "ok"), { once: true });
    dialog.returnValue = "";
    dialog.showModal();
    byId("confirm-cancel").focus();
  });
}

let toastTimer = null;
/** A short message at the bottom of the page: "error" (red, an alert) or "info" (neutral). */
export function toast(message, kind = "error") {
  const el = byId("toast");
  el.textContent = message;
  el.className = `toast ${kind}`;
  el.setAttribute("role", kind === "error" ? "alert" : "status");
  el.hidden = false;
  clearTimeout(toastTimer);
  toastTimer = setTimeout(
    () => {
      el.hidden = true;
    },
    kind === "error" ? 10000 : 4000,
  );
}

/** Run `action` with the button disabled; errors are shown, not thrown. */
export async function busy(button, action) {
  button.disabled = true;
  button.setAttribute("aria-busy", "true");
  try {
    return await action();
  } catch (error) {
    toast(error.message || String(error));
    return undefined;
  } finally {
    button.disabled = false;
    button.removeAttribute("aria-busy");
  }
}
