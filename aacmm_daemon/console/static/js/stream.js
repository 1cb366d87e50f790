// The live stream (WS /v1/points/stream): points, probe triggers and button changes. A message
// is one object with a "type", or a batch (a list of such objects, or {"points": [...]}), so
// the console follows a daemon that batches points as well as one that does not.

const listeners = { point: new Set(), trigger: new Set(), button: new Set(), state: new Set() };
let socket = null;
let retryMs = 500;
let connected = false;

export function on(type, callback) {
  listeners[type].add(callback);
  return () => listeners[type].delete(callback);
}

function emit(type, message) {
  for (const callback of listeners[type]) callback(message);
}

export function isOpen() {
  return connected;
}

function items(message) {
  if (Array.isArray(message)) return message.flatMap(items);
  if (message && Array.isArray(message.points)) {
    return message.points.map((point) => ({ type: "point", ...point }));
  }
  return [message];
}

export function dispatch(message) {
  for (const item of items(message)) {
    if (item && listeners[item.type]) emit(item.type, item);
  }
}

export function connect(rateHz = 10) {
  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  socket = new WebSocket(`${scheme}//${location.host}/v1/points/stream?rate_hz=${rateHz}`);
  socket.addEventListener("open", () => {
    connected = true;
    retryMs = 500;
    emit("state", { open: true });
  });
  socket.addEventListener("message", (event) => {
    try {
      dispatch(JSON.parse(event.data));
    } catch (error) {
      console.warn("unreadable stream message", error);
    }
  });
  socket.addEventListener("close", () => {
    connected = false;
    emit("state", { open: false });
    setTimeout(() => connect(rateHz), retryMs);
    retryMs = Math.min(retryMs * 2, 10000);
  });
}

/** The next live point at the joint angles `qDeg` (within `toleranceDeg`). */
export function nextPointAt(qDeg, toleranceDeg = 1e-3, timeoutMs = 15000) {
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => {
      stop();
      reject(new Error("the arm did not report the commanded pose in time"));
    }, timeoutMs);
    const stop = on("point", (point) => {
      const spread = Math.max(
        ...point.q_deg.map((q, i) => Math.abs(((q - qDeg[i] + 540) % 360) - 180)),
      );
      if (spread > toleranceDeg) return;
      clearTimeout(timer);
      stop();
      resolve(point);
    });
  });
}
