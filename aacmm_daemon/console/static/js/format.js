// Numbers on screen always carry their unit. The rules here are the console's contract with
// its tests: a length is shown with 4 decimals in mm (0.1 µm), or in exponent form when it is
// smaller than 0.001 mm, so that encoder-resolution figures stay readable.

export function num(value, digits = 4) {
  if (value === null || value === undefined || Number.isNaN(value)) return "—";
  const magnitude = Math.abs(value);
  if (magnitude !== 0 && magnitude < 10 ** -(digits - 1)) return value.toExponential(2);
  return value.toFixed(digits);
}

export function mm(value, digits = 4) {
  const text = num(value, digits);
  return text === "—" ? text : `${text} mm`;
}

export function deg(value, digits = 4) {
  const text = num(value, digits);
  return text === "—" ? text : `${text}°`;
}

export function quantity(value, unit, digits = 4) {
  if (unit === "deg") return deg(value, digits);
  return mm(value, digits);
}

export function hz(value) {
  return value === null || value === undefined ? "—" : `${value.toFixed(1)} Hz`;
}

export function time(unixSeconds) {
  if (!unixSeconds) return "—";
  return new Date(unixSeconds * 1000).toLocaleString();
}

export function count(value) {
  return value === null || value === undefined ? "—" : String(value);
}
