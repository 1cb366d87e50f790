// Hand-written SVG plots: grouped bars (residuals before/after per axis, log scale when the
// values span decades) and per-point bars with outliers marked by shape and label, not colour
// alone. Every plot has a title and a text description for screen readers.

import { num } from "./format.js";

const NS = "http://www.w3.org/2000/svg";

function s(tag, attrs = {}, text) {
  const el = document.createElementNS(NS, tag);
  for (const [key, value] of Object.entries(attrs)) el.setAttribute(key, String(value));
  if (text !== undefined) el.textContent = text;
  return el;
}

const LEFT = 70;
const TOP = 30;

/** The plot's frame: title, description, and the y grid with its ticks; `at` maps a value. */
function frame({ width, height, bottom, title, description, y }) {
  const svg = s("svg", {
    viewBox: `0 0 ${width} ${height}`,
    role: "img",
    class: "plot",
    "aria-label": title,
  });
  svg.append(s("title", {}, title), s("desc", {}, description));
  svg.append(s("text", { x: LEFT, y: 18, class: "plot-title" }, title));
  const plotH = height - bottom - TOP;
  for (const tick of y.ticks) {
    const py = TOP + plotH * (1 - y.at(tick));
    svg.append(
      s("line", { x1: LEFT, x2: width - 10, y1: py, y2: py, class: "grid" }),
      s("text", { x: LEFT - 6, y: py + 4, class: "tick", "text-anchor": "end" }, num(tick, 3)),
    );
  }
  return { svg, plotH };
}

/** Powers of ten from 10^lo to 10^hi, at most about seven of them, so the labels never touch. */
function decades(lo, hi) {
  const step = Math.max(1, Math.ceil((hi - lo) / 6));
  const ticks = [];
  for (let e = hi; e >= lo; e -= step) ticks.unshift(10 ** e);
  return ticks;
}

function scale(values, log) {
  const positive = values.filter((v) => v > 0);
  if (log && positive.length) {
    const lo = Math.floor(Math.log10(Math.min(...positive)));
    const hi = Math.ceil(Math.log10(Math.max(...positive)));
    const top = hi === lo ? hi + 1 : hi;
    return {
      at: (v) => (v > 0 ? (Math.log10(v) - lo) / (top - lo) : 0),
      ticks: decades(lo, top),
    };
  }
  const max = Math.max(...values, 0) || 1;
  return { at: (v) => Math.max(v, 0) / max, ticks: [0, max / 2, max] };
}

/**
 * Grouped bars: `groups` are the x categories (e.g. x, y, z, distance), `series` each
 * {name, className, values[]} (e.g. before, after), values in `unit`.
 */
export function groupedBars({ title, groups, series, unit = "mm", log = true }) {
  const width = 640;
  const height = 260;
  const left = LEFT;
  const bottom = 40;
  const top = TOP;
  const all = series.flatMap((serie) => serie.values.map(Math.abs));
  const span = Math.max(...all) / Math.max(Math.min(...all.filter((v) => v > 0)), 1e-300);
  const y = scale(all, log && span > 50);
  const description = series
    .map(
      (serie) =>
        `${serie.name}: ${groups.map((g, i) => `${g} ${num(serie.values[i])} ${unit}`).join(", ")}`,
    )
    .join("; ");
  const { svg, plotH } = frame({ width, height, bottom, title, description, y });
  svg.append(
    s(
      "text",
      {
        x: 12,
        y: top + plotH / 2,
        class: "tick",
        transform: `rotate(-90 12 ${top + plotH / 2})`,
        "text-anchor": "middle",
      },
      unit,
    ),
  );
  const groupW = (width - left - 10) / groups.length;
  const barW = (groupW * 0.7) / series.length;
  groups.forEach((group, g) => {
    const x0 = left + g * groupW + groupW * 0.15;
    series.forEach((serie, k) => {
      const value = Math.abs(serie.values[g]);
      const barH = plotH * y.at(value);
      const bar = s("rect", {
        x: x0 + k * barW,
        y: top + plotH - barH,
        width: barW - 2,
        height: Math.max(barH, 0.5),
        class: `bar ${serie.className}`,
      });
      bar.append(s("title", {}, `${group} ${serie.name}: ${num(serie.values[g])} ${unit}`));
      svg.append(bar);
    });
    svg.append(
      s(
        "text",
        { x: x0 + groupW * 0.35, y: height - bottom + 16, class: "tick", "text-anchor": "middle" },
        group,
      ),
    );
  });
  const legend = s("g", { class: "legend" });
  series.forEach((serie, k) => {
    const lx = width - 150 + k * 75;
    legend.append(
      s("rect", { x: lx, y: 6, width: 12, height: 12, class: `bar ${serie.className}` }),
      s("text", { x: lx + 16, y: 17, class: "tick" }, serie.name),
    );
  });
  svg.append(legend);
  return svg;
}

/** One bar per observation (its residual length, mm); outliers drawn hatched and labelled ✕. */
export function pointBars({ title, points, unit = "mm" }) {
  const width = 640;
  const height = 240;
  const left = LEFT;
  const bottom = 36;
  const top = TOP;
  const values = points.map((p) => p.value);
  const y = scale(values, false);
  const outliers = points.filter((p) => p.outlier).map((p) => p.label);
  const description = `${points.length} points, largest ${num(Math.max(...values, 0))} ${unit}; outliers: ${outliers.join(", ") || "none"}`;
  const { svg, plotH } = frame({ width, height, bottom, title, description, y });
  const step = (width - left - 10) / Math.max(points.length, 1);
  points.forEach((point, i) => {
    const barH = plotH * y.at(point.value);
    const x = left + i * step;
    const bar = s("rect", {
      x: x + step * 0.1,
      y: top + plotH - barH,
      width: Math.max(step * 0.8, 1),
      height: Math.max(barH, 0.5),
      class: point.outlier ? "bar outlier" : "bar after",
    });
    bar.append(
      s(
        "title",
        {},
        `${point.label}: ${num(point.value)} ${unit}${point.outlier ? " (outlier)" : ""}`,
      ),
    );
    svg.append(bar);
    if (point.outlier) {
      svg.append(
        s(
          "text",
          {
            x: x + step / 2,
            y: top + plotH - barH - 4,
            class: "outlier-mark",
            "text-anchor": "middle",
          },
          "✕",
        ),
      );
    }
  });
  svg.append(
    s(
      "text",
      { x: left, y: height - 10, class: "tick" },
      `observation (1…${points.length}); ✕ = outlier`,
    ),
  );
  return svg;
}
