// The daemon's public HTTP API, same origin, relative URLs. Writes carry the bearer token
// when the tab has one; a 401 or 403 asks the technician for it once and retries.

import { byId } from "./dom.js";

const TOKEN_KEY = "aacmm-daemon.token";

export class ApiError extends Error {
  constructor(status, problem) {
    super(problem?.detail || problem?.title || `HTTP ${status}`);
    this.status = status;
    this.problem = problem || {};
  }
}

export function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

export function forgetToken() {
  sessionStorage.removeItem(TOKEN_KEY);
}

/** Ask for the token in the page's dialog; resolves to the token, or null when cancelled. */
export function askToken(message) {
  const dialog = byId("token-dialog");
  const input = byId("token-input");
  if (dialog.open) {
    // Another request is asking already: share its answer.
    return new Promise((resolve) => {
      dialog.addEventListener("close", () => resolve(token()), { once: true });
    });
  }
  byId("token-reason").textContent = message;
  input.value = "";
  return new Promise((resolve) => {
    dialog.addEventListener(
      "close",
      () => {
        const value = input.value.trim();
        if (dialog.returnValue === "save" && value) {
          sessionStorage.setItem(TOKEN_KEY, value);
          resolve(value);
        } else {
          resolve(null);
        }
      },
      { once: true },
    );
    dialog.showModal();
    input.focus();
  });
}

async function send(method, path, body) {
  const headers = { Accept: "application/json" };
  const options = { method, headers, credentials: "same-origin", cache: "no-store" };
  if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    options.body = JSON.stringify(body);
  }
  const bearer = token();
  if (bearer && method !== "GET") headers.Authorization = `Bearer ${bearer}`;
  return fetch(path, options);
}

async function parse(response) {
  if (response.status === 204) return null;
  const type = response.headers.get("content-type") || "";
  if (type.includes("json")) return response.json();
  return response.text();
}

export async function request(method, path, body) {
  let response = await send(method, path, body);
  if (method !== "GET" && (response.status === 401 || response.status === 403)) {
    const problem = await parse(response);
    const reason =
      response.status === 401
        ? "This daemon asks for its API token before any change."
        : "The token given is not this daemon's. Enter it again.";
    if ((await askToken(reason)) === null) throw new ApiError(response.status, problem);
    response = await send(method, path, body);
  }
  const payload = await parse(response);
  if (!response.ok) throw new ApiError(response.status, payload);
  return payload;
}

export const get = (path) => request("GET", path);
export const post = (path, body) => request("POST", path, body);
export const del = (path) => request("DELETE", path);
