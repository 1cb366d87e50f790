// Small DOM helpers: build elements without innerHTML (no markup injection from data).

export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === undefined || value === null || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      el.addEventListener(key.slice(2), value);
    } else if (key === "className") {
      el.className = value;
    } else if (key === "dataset") {
      Object.assign(el.dataset, value);
    } else if (value === true) {
      el.setAttribute(key, "");
    } else {
      el.setAttribute(key, String(value));
    }
  }
  append(el, children);
  return el;
}

export function append(el, children) {
  for (const child of children.flat(Infinity)) {
    if (child === undefined || child === null || child === false) continue;
    el.append(child instanceof Node ? child : document.createTextNode(String(child)));
  }
  return el;
}

export function clear(el, ...children) {
  el.replaceChildren();
  return append(el, children);
}

export function byId(id) {
  return document.getElementById(id);
}

let uid = 0;
export function uniqueId(prefix) {
  uid += 1;
  return `${prefix}-${uid}`;
}

/** A labelled input: returns {row, input}. */
export function field(label, attrs = {}, hint = "") {
  const id = attrs.id || uniqueId("f");
  const input = h(attrs.tag === "select" ? "select" : "input", { ...attrs, tag: null, id });
  const row = h(
    "div",
    { className: "field" },
    h("label", { for: id }, label),
    input,
    hint ? h("span", { className: "hint" }, hint) : null,
  );
  return { row, input };
}

export function select(label, options, attrs = {}) {
  const { row, input } = field(label, { ...attrs, tag: "select" });
  for (const [value, text] of options) input.append(h("option", { value }, text));
  return { row, input };
}

export function table(headers, rows, attrs = {}) {
  return h(
    "table",
    attrs,
    h(
      "thead",
      {},
      h(
        "tr",
        {},
        headers.map((th) => h("th", { scope: "col" }, th)),
      ),
    ),
    h("tbody", {}, rows),
  );
}

/** A verdict is text and colour, never colour alone. */
export function verdict(pass, attrs = {}) {
  if (pass === null || pass === undefined) return h("span", { className: "verdict none" }, "—");
  return h(
    "span",
    { ...attrs, className: `verdict ${pass ? "pass" : "fail"}` },
    pass ? "PASS" : "FAIL",
  );
}
