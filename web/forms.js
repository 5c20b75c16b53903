// forms.js: reading form values and showing the server's field errors next to fields.
//
// A field is a `.field` element with data-field="dotted.key" (the name the server uses
// in `errors[].field`) holding the control(s) and a `.field-error` paragraph. Values are
// not checked here: the server is the authority and its message is shown as given.

import { h } from "./util.js";

/** A text input's value as the server should see it: a number if it reads as one. */
export function numberOrText(input) {
  const raw = input.value.trim();
  if (raw === "") return undefined;
  const n = Number(raw);
  return Number.isFinite(n) && /^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/.test(raw) ? n : raw;
}

/** Sets a dotted key ("time.end") in a nested object. */
export function setPath(obj, dotted, value) {
  if (value === undefined) return obj;
  const keys = dotted.split(".");
  let o = obj;
  for (const k of keys.slice(0, -1)) {
    if (typeof o[k] !== "object" || o[k] === null || Array.isArray(o[k])) o[k] = {};
    o = o[k];
  }
  o[keys[keys.length - 1]] = value;
  return obj;
}

/** Merges plain object b into a (nested objects merged, everything else replaced). */
export function deepMerge(a, b) {
  for (const [k, v] of Object.entries(b)) {
    if (v && typeof v === "object" && !Array.isArray(v) && a[k] && typeof a[k] === "object" && !Array.isArray(a[k])) {
      deepMerge(a[k], v);
    } else {
      a[k] = v;
    }
  }
  return a;
}

export function clearErrors(form, general) {
  for (const f of form.querySelectorAll(".field.invalid")) f.classList.remove("invalid");
  for (const p of form.querySelectorAll(".field-error")) { p.textContent = ""; p.hidden = true; }
  for (const c of form.querySelectorAll("[aria-invalid]")) c.removeAttribute("aria-invalid");
  if (general) { general.replaceChildren(); general.hidden = true; }
}

/** The .field of a server field name: exact, then without [i], then its parents. */
function fieldFor(form, name, prefixes) {
  const fields = new Map([...form.querySelectorAll(".field[data-field]")].map((f) => [f.dataset.field, f]));
  const candidates = [];
  for (const prefix of ["", ...prefixes]) {
    if (prefix && !name.startsWith(prefix)) continue;
    let key = name.slice(prefix.length).replace(/\[\d+\]/g, "");
    while (key) {
      candidates.push(key);
      const dot = key.lastIndexOf(".");
      key = dot > 0 ? key.slice(0, dot) : "";
    }
  }
  for (const key of [name, ...candidates]) if (fields.has(key)) return fields.get(key);
  return null;
}

/**
 * Shows errors [{field, message}] next to their fields; the others (and the detail when
 * no error matched a field) go in the general box. Focuses the first bad control.
 */
export function showErrors(form, general, errors, { detail = "", prefixes = ["params."] } = {}) {
  clearErrors(form, general);
  const loose = [];
  let first = null;
  for (const e of errors) {
    const field = e.field ? fieldFor(form, e.field, prefixes) : null;
    if (!field) { loose.push(e); continue; }
    field.classList.add("invalid");
    const p = field.querySelector(".field-error");
    const text = field.dataset.field === e.field ? e.message : `${e.field}: ${e.message}`;
    p.textContent = p.textContent ? `${p.textContent}; ${text}` : text;
    p.hidden = false;
    const control = field.querySelector("input, select, textarea");
    if (control) {
      control.setAttribute("aria-invalid", "true");
      if (!first) first = control;
    }
  }
  if (loose.length || (!errors.length && detail)) {
    const list = document.createElement("ul");
    for (const e of loose) {
      const li = document.createElement("li");
      li.textContent = e.field ? `${e.field}: ${e.message}` : e.message;
      list.append(li);
    }
    if (!loose.length) {
      const li = document.createElement("li");
      li.textContent = detail;
      list.append(li);
    }
    general.append(list);
    general.hidden = false;
  }
  if (first) first.focus();
  else if (!general.hidden) general.focus();
}

/** Fills a preset <select> and returns the presets by name. */
export function fillPresets(select, presets) {
  select.replaceChildren(...presets.map((p) => h("option", { value: p.name, text: p.name })));
  return new Map(presets.map((p) => [p.name, p]));
}

/**
 * What the job and the study forms share: the general error and status lines, a preset
 * <select> whose choice fills the fields (applyPreset(), the subclass's), and submit().
 * ids: {error, status, preset} of the form's elements.
 */
export class PresetForm {
  constructor(form, { onSubmitted }, ids) {
    this.form = form;
    this.onSubmitted = onSubmitted;
    this.general = form.querySelector(`#${ids.error}`);
    this.status = form.querySelector(`#${ids.status}`);
    this.preset = form.querySelector(`#${ids.preset}`);
    this.presets = new Map();
    this.preset.addEventListener("change", () => this.applyPreset());
    form.addEventListener("submit", (e) => { e.preventDefault(); this.submit(); });
  }

  setPresets(presets) {
    this.presets = fillPresets(this.preset, presets);
    this.applyPreset();
  }

  /** The preset chosen in the select, or undefined. */
  chosenPreset() {
    return this.presets.get(this.preset.value);
  }
}
