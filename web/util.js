// util.js: small formatting and DOM helpers shared by the views.

export const LIVE_STATUSES = new Set(["queued", "running"]);

/** "KF1 · laminar · water · l0 14.6 mm · 0.3 s" of a resolved params object. */
export function describeParams(p) {
  if (!p) return "";
  const parts = [];
  if (p.scenario && p.scenario !== "dam-break") parts.push(p.scenario);
  if (p.kernel) parts.push(p.kernel);
  const model = p.turbulence && p.turbulence.model;
  if (model) {
    parts.push(model === "constant" ? `constant \u03bd\u209c ${p.turbulence.eddy_viscosity} m\u00b2/s` : model);
  }
  if (p.phases) parts.push(p.phases);
  if (Number.isFinite(p.particle_spacing)) parts.push(`l0 ${(p.particle_spacing * 1000).toPrecision(3)} mm`);
  if (p.time && Number.isFinite(p.time.end)) parts.push(`${p.time.end} s`);
  return parts.join(" \u00b7 ");
}

/** The badge class and text of a job: succeeded runs that went unstable say so. */
export function statusOf(job) {
  if (job.status === "succeeded" && job.result && job.result.stable === false) {
    return { cls: "unstable", text: "unstable" };
  }
  return { cls: job.status, text: job.status };
}

export function formatSeconds(s) {
  if (!Number.isFinite(s)) return "\u2013";
  if (s < 60) return `${s < 10 ? s.toFixed(1) : Math.round(s)} s`;
  const m = Math.floor(s / 60);
  return `${m} min ${Math.round(s - 60 * m)} s`;
}

export function formatNumber(v, digits = 3) {
  if (v === null || v === undefined || !Number.isFinite(v)) return "\u2013";
  const a = Math.abs(v);
  if (a !== 0 && (a >= 1e5 || a < 1e-3)) return v.toExponential(digits - 1);
  return String(Number(v.toPrecision(digits)));
}

/** document.createElement with properties, attributes ("aria-*", "data-*") and children. */
export function h(tag, props = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") el.className = v;
    else if (k === "text") el.textContent = v;
    else if (k.startsWith("aria-") || k.startsWith("data-") || k === "role" || k === "for") el.setAttribute(k, v);
    else el[k] = v;
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    el.append(c instanceof Node ? c : String(c));
  }
  return el;
}

/** Reads a small numeric CSV (comment lines start with #) into {columns, rows}. */
export function parseCsv(text) {
  const lines = text.split(/\r?\n/).filter((l) => l.trim() && !l.startsWith("#"));
  const columns = lines[0].split(",").map((c) => c.trim());
  const rows = lines.slice(1).map((l) => l.split(",").map((c) => c.trim()));
  return { columns, rows };
}

/** A static file of web/ (reference data), fetched once. */
const cache = new Map();
export function staticText(path) {
  if (!cache.has(path)) {
    cache.set(path, fetch(path).then((r) => {
      if (!r.ok) throw new Error(`${path}: HTTP ${r.status}`);
      return r.text();
    }));
  }
  return cache.get(path);
}

/** Calls fn every ms milliseconds while the page is visible; returns a stop function. */
export function every(ms, fn) {
  let timer = 0, stopped = false;
  const run = async () => {
    timer = 0;
    if (stopped) return;
    if (document.visibilityState !== "hidden") {
      try { await fn(); } catch (err) { if (err && err.name !== "AbortError") console.warn(err); }
    }
    if (!stopped) timer = setTimeout(run, ms);
  };
  timer = setTimeout(run, ms);
  return () => { stopped = true; clearTimeout(timer); };
}
