// study.js: a parameter sweep (GET /api/studies/{id}): the kernel x closure table
// coloured by how long each run stayed stable (with the study paper's Table 3 beside each
// cell when the sweep is kernel x turbulence.model), and the free-surface count curves of
// the closures overlaid for one kernel. Also the form that submits such a sweep.

import { api, ApiError } from "./api.js";
import { LinePlot } from "./plot.js";
import { clearErrors, showErrors, numberOrText, setPath, PresetForm } from "./forms.js";
import { h, parseCsv, staticText, formatNumber, LIVE_STATUSES } from "./util.js";

const POLL_MS = 2000;
const CURVE_COLOURS = ["#1f5fa8", "#d9480f", "#2b8a3e", "#862e9c", "#c2255c", "#5c940d", "#0b7285", "#e67700"];
const PAPER_COLUMN = { none: "inviscid", constant: "constant", "mixing-length": "mixing_length" };

/** The study paper's Table 3: Map kernel -> {inviscid, constant, mixing_length} texts. */
let paperTable = null;
function paperTable3() {
  if (!paperTable) {
    paperTable = staticText("data/paper_table3_stable_duration.csv").then((text) => {
      const { columns, rows } = parseCsv(text);
      return new Map(rows.map((r) => [r[0], Object.fromEntries(columns.slice(1).map((c, i) => [c, r[i + 1]]))]));
    });
  }
  return paperTable;
}

/** Colour of a stable duration: red (unstable at once) to green (stable to the end). */
export function durationColour(fraction) {
  const f = Math.max(0, Math.min(1, fraction));
  return `hsl(${Math.round(f * 120)}, 62%, ${f >= 1 ? 78 : 82}%)`;
}

/** ["time.end = 0.2", ...] of a nested params object. */
function flatten(obj, prefix = "") {
  return Object.entries(obj).flatMap(([k, v]) => (v && typeof v === "object" && !Array.isArray(v)
    ? flatten(v, `${prefix}${k}.`) : [`${prefix}${k} = ${label(v)}`]));
}

function label(value) {
  return typeof value === "string" ? value : JSON.stringify(value);
}

export class StudyView {
  constructor(root, { navigate }) {
    this.root = root;
    this.navigate = navigate;
    this.$ = (id) => root.querySelector(`#${id}`);
    this.plot = new LinePlot(this.$("plot-study"), {
      xLabel: "t (s)", yLabel: "free-surface particles", legendAt: "bottom",
    });
    this.row = this.$("study-row");
    this.row.addEventListener("change", () => this.drawCurves());
    this.statsCache = new Map();  // job id -> {status, columns}
    this.study = null;
    this.timer = 0;
  }

  async open(id) {
    this.close();
    this.id = id;
    this.generation = (this.generation || 0) + 1;
    this.abort = new AbortController();
    this.root.hidden = false;
    this.$("study-id").textContent = id;
    this.setState("", "Loading\u2026");
    this.paper = await paperTable3().catch(() => null);
    await this.refresh();
  }

  close() {
    if (this.abort) this.abort.abort();
    clearTimeout(this.timer);
    this.timer = 0;
    this.study = null;
  }

  hide() {
    this.close();
    this.root.hidden = true;
  }

  setState(cls, text) {
    const el = this.$("study-state");
    el.className = `state ${cls}`;
    el.textContent = text;
  }

  async refresh() {
    const gen = this.generation;
    let study;
    try {
      study = await api.study(this.id, this.abort.signal);
    } catch (err) {
      if (err.name === "AbortError" || gen !== this.generation) return;
      this.setState("failed", err instanceof ApiError && err.status === 404
        ? `There is no study with id ${this.id}.` : `The study could not be loaded: ${err.message}`);
      return;
    }
    if (gen !== this.generation) return;
    this.study = study;
    this.jobs = new Map((study.jobs || []).map((j) => [j.id, j]));
    this.render();
    const c = study.counts || {};
    if ((c.queued || 0) + (c.running || 0) > 0) this.timer = setTimeout(() => this.refresh(), POLL_MS);
  }

  render() {
    const s = this.study;
    const c = s.counts || {};
    const total = Object.values(c).reduce((a, b) => a + b, 0);
    this.$("study-counts").textContent =
      `${total} runs: ${["succeeded", "running", "queued", "failed", "cancelled"]
        .filter((k) => c[k]).map((k) => `${c[k]} ${k}`).join(", ")}`;
    const base = s.base || {};
    const varied = Object.entries(s.vary || {}).map(([k, v]) => `${k} \u2208 {${v.map(label).join(", ")}}`);
    this.$("study-summary").textContent =
      `Base: ${base.preset ? `preset ${base.preset}` : "dam-break"}` +
      (base.params ? `, ${flatten(base.params).join(", ")}` : "") + `. Varied: ${varied.join("; ")}.`;
    const live = (c.queued || 0) + (c.running || 0);
    if (live) this.setState("running", `${live} of ${total} runs still queued or running; the table fills in as they finish.`);
    else if (c.failed) this.setState("failed", `${c.failed} runs failed (see All runs).`);
    else this.setState("succeeded", "All runs finished.");
    this.renderTable();
    this.renderRuns();
    this.fillRowSelect();
    this.drawCurves();
  }

  endTime(jobId) {
    const j = this.jobs.get(jobId);
    return j && j.params && j.params.time ? j.params.time.end : NaN;
  }

  renderTable() {
    const table = this.$("study-table");
    const caption = table.querySelector("caption");
    const t = this.study.table;
    table.replaceChildren(caption);
    if (!t) {
      caption.textContent = "No table: the study varies more than two keys (see All runs).";
      this.$("study-legend").replaceChildren();
      return;
    }
    caption.textContent = "Simulated time each run stayed stable (s); click a cell to open its run";
    const columns = t.columns_key ? t.columns : [null];
    const paperShape = t.rows_key === "kernel" && t.columns_key === "turbulence.model";
    const head = h("tr", {}, h("th", { scope: "col", text: t.columns_key ? `${t.rows_key} \u2193 / ${t.columns_key} \u2192` : t.rows_key }),
      ...columns.map((v) => h("th", { scope: "col", text: v === null ? "stable until" : label(v) })));
    const body = t.rows.map((rv, r) => h("tr", {},
      h("th", { scope: "row", text: label(rv) }),
      ...columns.map((cv, ci) => this.cell(t.cells[r][ci], paperShape ? this.paperValue(rv, cv) : null))));
    table.append(h("thead", {}, head), h("tbody", {}, ...body));
    this.$("study-legend").replaceChildren(
      h("span", { text: "Colour: time stable as a fraction of the end time" }),
      h("div", { class: "ramp", style: `background: linear-gradient(to right, ${[0, 0.25, 0.5, 0.75, 1].map(durationColour).join(", ")})` }),
      h("div", { class: "ends" }, h("span", { text: "unstable at once" }), h("span", { text: "stable to the end" })),
      paperShape ? h("span", { class: "muted", text: "\u201cpaper\u201d: the study's Table 3 (two-phase, l0 = 0.016 m, 4 s)" }) : null,
    );
  }

  paperValue(kernel, model) {
    if (!this.paper) return null;
    const row = this.paper.get(kernel);
    const col = PAPER_COLUMN[model];
    return row && col ? row[col] : null;
  }

  cell(cell, paper) {
    if (!cell) return h("td", {}, h("span", { class: "muted", text: "\u2013" }));
    const run = (this.study.runs || []).find((r) => r.job_id === cell.job_id) || {};
    const end = this.endTime(cell.job_id);
    let text, colour = "", reason = "";
    if (cell.status === "succeeded") {
      const until = Number(cell.stable_until);
      if (cell.stable) {
        text = `> ${formatNumber(end)}`;
        colour = durationColour(1);
      } else {
        text = formatNumber(until);
        colour = durationColour(Number.isFinite(end) && end > 0 ? until / end : 0);
        reason = run.instability_reason || "";
      }
    } else if (cell.status === "failed") {
      text = "failed"; colour = "#eeeeee"; reason = run.error || "";
    } else {
      text = cell.status;
      const job = this.jobs.get(cell.job_id);
      if (job && job.status === "running") text = `running ${Math.round(100 * (job.progress || 0))} %`;
      colour = "#f3f5f8";
    }
    const a = h("a", { href: `?job=${encodeURIComponent(cell.job_id)}`, "data-status": cell.status,
      "data-stable": String(cell.stable), title: reason || undefined },
    h("span", { class: "value", text }),
    reason ? h("span", { class: "reason", text: reason.length > 48 ? `${reason.slice(0, 46)}\u2026` : reason }) : null,
    paper ? h("span", { class: "paper", text: `paper: ${paper.replace(">", "> ")}` }) : null);
    a.addEventListener("click", (e) => {
      if (e.button !== 0 || e.metaKey || e.ctrlKey || e.shiftKey) return;
      e.preventDefault();
      this.navigate({ job: cell.job_id });
    });
    const td = h("td", {}, a);
    td.style.background = colour;
    return td;
  }

  renderRuns() {
    const s = this.study;
    const keys = Object.keys(s.vary || {});
    const head = h("tr", {}, ...keys.map((k) => h("th", { text: k })),
      ...["status", "stable until (s)", "instability", "mean free-surface count", "front error"].map((k) => h("th", { text: k })));
    const rows = (s.runs || []).map((r) => {
      const link = h("a", { href: `?job=${encodeURIComponent(r.job_id)}`, text: r.status });
      link.addEventListener("click", (e) => { e.preventDefault(); this.navigate({ job: r.job_id }); });
      return h("tr", {}, ...keys.map((k) => h("td", { text: label(r.values ? r.values[k] : "") })),
        h("td", {}, link),
        h("td", { text: r.stable === true ? `stable (${formatNumber(r.stable_until)})` : formatNumber(r.stable_until) }),
        h("td", { text: r.instability_reason || r.error || "" }),
        h("td", { text: formatNumber(r.mean_free_surface_count) }),
        h("td", { text: Number.isFinite(r.front_error) ? `${(100 * r.front_error).toFixed(1)} %` : "\u2013" }));
    });
    this.$("study-runs").replaceChildren(h("thead", {}, head), h("tbody", {}, ...rows));
  }

  fillRowSelect() {
    const t = this.study.table;
    const box = this.row.closest("label");
    if (!t || !t.columns_key) { box.hidden = true; return; }
    box.hidden = false;
    box.firstChild.textContent = `${t.rows_key} `;
    const values = t.rows.map(label);
    const current = this.row.value;
    if ([...this.row.options].map((o) => o.value).join("|") !== values.join("|")) {
      this.row.replaceChildren(...values.map((v) => h("option", { value: v, text: v })));
      if (values.includes(current)) this.row.value = current;
    }
  }

  /** The curves to overlay: one per column of the chosen row (or every row of a 1-key table). */
  curves() {
    const t = this.study.table;
    if (!t) return [];
    if (!t.columns_key) {
      return t.rows.map((rv, r) => ({ name: label(rv), cell: t.cells[r][0] }));
    }
    const r = Math.max(0, t.rows.map(label).indexOf(this.row.value));
    return t.columns.map((cv, ci) => ({ name: label(cv), cell: t.cells[r][ci] }));
  }

  async drawCurves() {
    const t = this.study && this.study.table;
    this.$("study-plot-title").textContent = t && t.columns_key
      ? `Free-surface particles by ${t.columns_key}, ${t.rows_key} = ${this.row.value}`
      : "Free-surface particles of each run";
    const curves = this.curves().filter((c) => c.cell);
    const gen = this.generation;
    await Promise.all(curves.map((c) => this.statsOf(c.cell.job_id)));
    if (gen !== this.generation) return;
    const ends = curves.map((c) => this.endTime(c.cell.job_id)).filter(Number.isFinite);
    const series = curves.map((c, i) => {
      const st = this.statsCache.get(c.cell.job_id);
      const cols = (st && st.columns) || {};
      return {
        name: c.name + (c.cell.stable === false ? " (unstable)" : ""),
        x: cols.t || [], y: cols.free_surface_count || [],
        color: CURVE_COLOURS[i % CURVE_COLOURS.length],
        dash: i >= CURVE_COLOURS.length ? [6, 3] : undefined,
        endMark: c.cell.stable === false,
      };
    });
    // While runs are pending the axis spans the end time; then the rows there are.
    const c = this.study.counts || {};
    const live = (c.queued || 0) + (c.running || 0) > 0;
    this.plot.set({ series, xDomain: live && ends.length ? [0, Math.max(...ends)] : null });
  }

  async statsOf(jobId) {
    const cached = this.statsCache.get(jobId);
    const job = this.jobs.get(jobId);
    const status = job ? job.status : "";
    if (cached && cached.status === status && !LIVE_STATUSES.has(status)) return cached;
    if (status === "queued") return null;
    try {
      const stats = await api.stats(jobId, this.abort.signal);
      const entry = { status, columns: stats.columns || {} };
      this.statsCache.set(jobId, entry);
      return entry;
    } catch {
      return null;
    }
  }
}

const KERNELS = ["KF1", "KF2", "KF3", "KF4", "KF5", "KF6"];
const MODELS = [["none", true], ["laminar", false], ["constant", true], ["mixing-length", true], ["smagorinsky", false]];

/** The form that submits a kernel x closure study (POST /api/studies). */
export class StudyForm extends PresetForm {
  constructor(form, options) {
    super(form, options, { error: "study-form-error", status: "study-form-status", preset: "s-preset" });
    const checks = (box, name, items) => box.replaceChildren(...items.map(([v, on]) =>
      h("label", {}, h("input", { type: "checkbox", name, value: v, checked: on }), v)));
    checks(form.querySelector("#s-kernels"), "kernel", KERNELS.map((k) => [k, true]));
    checks(form.querySelector("#s-models"), "model", MODELS);
  }

  applyPreset() {
    const p = this.chosenPreset();
    if (!p) return;
    const q = p.params;
    this.form.querySelector("#s-phases").value = q.phases;
    this.form.querySelector("#s-nut").value = String(q.turbulence.eddy_viscosity);
    this.form.querySelector("#s-l0").value = String(q.particle_spacing);
    this.form.querySelector("#s-end").value = String(q.time.end);
    clearErrors(this.form, this.general);
  }

  body() {
    const params = {};
    setPath(params, "phases", this.form.querySelector("#s-phases").value);
    setPath(params, "turbulence.eddy_viscosity", numberOrText(this.form.querySelector("#s-nut")));
    setPath(params, "particle_spacing", numberOrText(this.form.querySelector("#s-l0")));
    setPath(params, "time.end", numberOrText(this.form.querySelector("#s-end")));
    const checked = (name) => [...this.form.querySelectorAll(`input[name="${name}"]:checked`)].map((i) => i.value);
    return {
      base: { preset: this.preset.value, params },
      vary: { kernel: checked("kernel"), "turbulence.model": checked("model") },
    };
  }

  async submit() {
    const button = this.form.querySelector("button[type=submit]");
    button.disabled = true;
    this.status.textContent = "Submitting\u2026";
    try {
      const study = await api.submitStudy(this.body());
      clearErrors(this.form, this.general);
      this.status.textContent = `Study ${study.id.slice(0, 8)} submitted`;
      this.onSubmitted(study);
    } catch (err) {
      this.status.textContent = "";
      if (!(err instanceof ApiError)) throw err;
      showErrors(this.form, this.general, err.errors, { detail: err.message, prefixes: ["base.params."] });
    } finally {
      button.disabled = false;
    }
  }
}
