// What every screen needs to know about the daemon: its device status (polled), whether it is
// an emulator, and which optional API features it has (read from its OpenAPI schema).

import { get } from "./api.js";

export const daemon = {
  device: null,
  features: { tokenRequired: false, mpe: false },
};

const listeners = new Set();

export function onDevice(callback) {
  listeners.add(callback);
  if (daemon.device) callback(daemon.device);
  return () => listeners.delete(callback);
}

export function isEmulator() {
  return daemon.device?.mode === "emulator";
}

export async function refreshDevice() {
  try {
    daemon.device = await get("v1/device");
  } catch (error) {
    daemon.device = { ...(daemon.device || {}), unreachable: true, connected: false };
  }
  for (const callback of listeners) callback(daemon.device);
  return daemon.device;
}

export function pollDevice(periodMs = 1000) {
  const tick = async () => {
    await refreshDevice();
    setTimeout(tick, periodMs);
  };
  return tick();
}

export async function loadFeatures() {
  try {
    const schema = await get("openapi.json");
    daemon.features.tokenRequired = Boolean(schema.components?.securitySchemes?.bearer);
    const request = schema.components?.schemas?.VerificationRequest;
    daemon.features.mpe = Boolean(request?.properties?.mpe_mm);
  } catch (error) {
    console.warn("the OpenAPI schema could not be read", error);
  }
  return daemon.features;
}
