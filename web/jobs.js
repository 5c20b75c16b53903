// jobs.js: the sidebar: the job list with live progress (GET /api/jobs, polled), the
// studies among those jobs, and the form that submits a job from a preset
// (POST /api/jobs), showing the server's 422 field errors next to the fields.

import { api, ApiError } from "./api.js";
import { clearErrors, showErrors, numberOrText, setPath, deepMerge, PresetForm } from "./forms.js";
import { describeParams, statusOf, formatSeconds, formatNumber, h, LIVE_STATUSES } from "./util.js";

const PAGE = 30;
const span = (text) => h("span", { text });
const POLL_LIVE_MS = 1000;
const POLL_IDLE_MS = 4000;

/** The job list and the studies list. */
export class JobList {
  constructor({ list, empty, more, filter, studyList, studyEmpty }, { navigate }) {
    this.el = { list, empty, more, filter, studyList, studyEmpty };
    this.navigate = navigate;
    this.items = new Map();  // id -> {li, job}
    this.order = [];         // ids, newest first
    this.extra = new Set();  // ids loaded by "Load more"
    this.gen = 0;            // bumped by clear(): older answers are dropped
    this.next = null;
    this.selected = null;
    this.selectedStudy = null;
    this.timer = 0;
    more.addEventListener("click", () => this.loadMore());
    filter.addEventListener("change", () => { this.clear(); this.refresh(); });
  }

  clear() {
    this.gen = (this.gen || 0) + 1;  // answers to requests made before are dropped
    this.items.clear();
    this.order = [];
    this.extra.clear();
    this.next = null;
    this.el.list.replaceChildren();
  }

  start() {
    const loop = async () => {
      this.timer = 0;
      if (document.visibilityState !== "hidden") await this.refresh();
      const live = [...this.items.values()].some(({ job }) => LIVE_STATUSES.has(job.status));
      this.timer = setTimeout(loop, live ? POLL_LIVE_MS : POLL_IDLE_MS);
    };
    loop();
  }

  /** Polls soon (after a submission). */
  poke() {
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.start(), 50);
  }

  async refresh() {
    let page;
    const gen = this.gen;
    try {
      page = await api.jobs({ status: this.el.filter.value, limit: PAGE });
      if (gen !== this.gen) return;
    } catch (err) {
      this.el.empty.textContent = `Jobs unavailable: ${err.message}`;
      this.el.empty.hidden = false;
      return;
    }
    const fresh = page.jobs.map((j) => j.id);
    // Older pages loaded with "Load more" stay as they were.
    const kept = this.order.filter((id) => this.extra.has(id) && !fresh.includes(id));
    if (!this.extra.size) this.next = page.next;
    for (const job of page.jobs) this.upsert(job);
    for (const id of this.order) {
      if (!fresh.includes(id) && !kept.includes(id)) { this.items.get(id).li.remove(); this.items.delete(id); }
    }
    this.order = [...fresh, ...kept];
    // The studies list comes from the server; after an error the last one stays.
    const studies = await api.studies().then((r) => r.studies, () => null);
    if (gen !== this.gen) return;
    if (studies) this.studies = studies;
    this.layout();
  }

  async loadMore() {
    if (!this.next) return;
    const gen = this.gen;
    try {
      const page = await api.jobs({ status: this.el.filter.value, limit: PAGE, cursor: this.next });
      if (gen !== this.gen) return;
      for (const job of page.jobs) {
        this.upsert(job);
        this.extra.add(job.id);
        if (!this.order.includes(job.id)) this.order.push(job.id);
      }
      this.next = page.next;
      this.layout();
    } catch (err) {
      this.el.empty.textContent = `Jobs unavailable: ${err.message}`;
      this.el.empty.hidden = false;
    }
  }

  /** Updates a job shown elsewhere (the job view polls it faster). */
  update(job) {
    if (this.items.has(job.id)) this.upsert(job);
  }

  upsert(job) {
    let item = this.items.get(job.id);
    if (!item) {
      const a = h("a", { href: `?job=${encodeURIComponent(job.id)}` });
      a.addEventListener("click", (e) => {
        if (e.button !== 0 || e.metaKey || e.ctrlKey || e.shiftKey || e.altKey) return;
        e.preventDefault();
        this.navigate({ job: job.id });
      });
      const li = h("li", { "data-job": job.id }, a);
      item = { li, a, job };
      this.items.set(job.id, item);
    }
    item.job = job;
    const s = statusOf(job);
    const p = job.params || {};
    const children = [
      h("span", { class: `badge ${s.cls}`, text: s.text }),
      h("span", { class: "desc", title: describeParams(p) },
        h("code", { text: job.id.slice(0, 8) }), " ", describeParams(p)),
    ];
    const sub = h("span", { class: "sub" });
    if (LIVE_STATUSES.has(job.status)) {
      const pr = h("progress", { max: 1, value: job.progress || 0, "aria-label": `progress of job ${job.id}` });
      sub.append(pr, span(`${Math.round(100 * (job.progress || 0))} %`));
      if (job.status === "running") {
        sub.append(span(`t = ${(job.sim_time || 0).toFixed(3)} s`));
        if (Number.isFinite(job.eta_s)) sub.append(span(`eta ${formatSeconds(job.eta_s)}`));
      }
    } else if (job.status === "failed" && job.error) {
      sub.append(h("span", { text: job.error.slice(0, 80) }));
    } else if (job.result) {
      const r = job.result;
      sub.append(span(r.stable === false ? `unstable at t = ${formatNumber(r.stable_until, 4)} s` : `t = ${formatNumber(r.sim_time ?? job.sim_time, 4)} s`));
      if (Number.isFinite(r.wall_time_s)) sub.append(span(`${formatSeconds(r.wall_time_s)} wall`));
    } else if (job.status === "cancelled") {
      sub.append(span(`cancelled at t = ${(job.sim_time || 0).toFixed(3)} s`));
    }
    if (job.study) sub.append(span("in a study"));
    item.a.replaceChildren(...children, sub);
    if (job.id === this.selected) item.a.setAttribute("aria-current", "page");
    else item.a.removeAttribute("aria-current");
  }

  layout() {
    const list = this.el.list;
    this.order.forEach((id, i) => {
      const li = this.items.get(id).li;
      if (list.children[i] !== li) list.insertBefore(li, list.children[i] || null);
    });
    this.el.empty.textContent = "No jobs yet.";
    this.el.empty.hidden = this.order.length > 0;
    this.el.more.hidden = !this.next;
    this.layoutStudies();
  }

  select(id) {
    this.selected = id;
    for (const [jid, item] of this.items) {
      if (jid === id) item.a.setAttribute("aria-current", "page");
      else item.a.removeAttribute("aria-current");
    }
  }

  selectStudy(id) {
    this.selectedStudy = id;
    this.layoutStudies();
  }

  layoutStudies() {
    const items = (this.studies || []).map((s) => {
      const c = s.counts || {};
      const total = Object.values(c).reduce((a, b) => a + b, 0);
      const live = (c.queued || 0) + (c.running || 0);
      const a = h("a", { href: `?study=${encodeURIComponent(s.id)}` },
        h("span", { class: `badge ${live ? "running" : "succeeded"}`, text: live ? "running" : "done" }),
        h("span", {}, h("code", { text: s.id.slice(0, 8) }), ` ${total - live} of ${total} runs done`));
      if (s.id === this.selectedStudy) a.setAttribute("aria-current", "page");
      a.addEventListener("click", (e) => {
        if (e.button !== 0 || e.metaKey || e.ctrlKey || e.shiftKey || e.altKey) return;
        e.preventDefault();
        this.navigate({ study: s.id });
      });
      return h("li", {}, a);
    });
    this.el.studyList.replaceChildren(...items);
    this.el.studyEmpty.hidden = items.length > 0;
  }
}

/** The main parameters of the form: [control id, dotted key]. */
const JOB_FIELDS = [
  ["f-kernel", "kernel"],
  ["f-model", "turbulence.model"],
  ["f-nut", "turbulence.eddy_viscosity"],
  ["f-phases", "phases"],
  ["f-l0", "particle_spacing"],
  ["f-end", "time.end"],
];

function get(obj, dotted) {
  return dotted.split(".").reduce((o, k) => (o && typeof o === "object" ? o[k] : undefined), obj);
}

export class JobForm extends PresetForm {
  constructor(form, options) {
    super(form, options, { error: "job-form-error", status: "job-form-status", preset: "f-preset" });
    this.presetDesc = form.querySelector("#f-preset-desc");
    form.querySelector("#f-model").addEventListener("change", () => this.updateEddyHint());
  }

  applyPreset() {
    const p = this.chosenPreset();
    if (!p) return;
    this.presetDesc.textContent = p.description || "";
    for (const [id, key] of JOB_FIELDS) {
      const control = this.form.querySelector(`#${id}`);
      const v = get(p.params, key);
      if (v !== undefined && v !== null) control.value = String(v);
    }
    this.updateEddyHint();
    clearErrors(this.form, this.general);
  }

  updateEddyHint() {
    const model = this.form.querySelector("#f-model").value;
    this.form.querySelector("#f-nut-hint").textContent =
      model === "constant" ? "the constant closure's \u03bd\u209c" : "only the constant closure uses it";
  }

  /** The job body: {preset, params} with the form's main fields (and the JSON extras). */
  body() {
    const params = {};
    for (const [id, key] of JOB_FIELDS) {
      const control = this.form.querySelector(`#${id}`);
      const value = control.tagName === "SELECT" ? control.value : numberOrText(control);
      setPath(params, key, value);
    }
    const extra = this.form.querySelector("#f-extra").value.trim();
    if (extra) {
      let parsed;
      try { parsed = JSON.parse(extra); } catch (err) {
        throw new FormProblem("extra", `not JSON: ${err.message}`);
      }
      if (!parsed || typeof parsed !== "object" || Array.isArray(parsed)) {
        throw new FormProblem("extra", "must be a JSON object of parameters");
      }
      deepMerge(params, parsed);
    }
    return { preset: this.preset.value, params };
  }

  async submit() {
    const button = this.form.querySelector("#f-submit");
    let body;
    try {
      body = this.body();
    } catch (err) {
      if (!(err instanceof FormProblem)) throw err;
      showErrors(this.form, this.general, [{ field: err.field, message: err.message }]);
      return;
    }
    button.disabled = true;
    this.status.textContent = "Submitting\u2026";
    try {
      const job = await api.submit(body);
      clearErrors(this.form, this.general);
      this.status.textContent = `Submitted ${job.id.slice(0, 8)}`;
      this.onSubmitted(job);
    } catch (err) {
      this.status.textContent = "";
      if (err instanceof ApiError) {
        const detail = err.status === 503
          ? "The queue is full; try again in a moment."
          : err.status === 401 || err.status === 403
            ? `${err.message} (set the API token at the top right)`
            : err.message;
        showErrors(this.form, this.general, err.errors, { detail });
      } else {
        throw err;
      }
    } finally {
      button.disabled = false;
    }
  }
}

export class FormProblem extends Error {
  constructor(field, message) {
    super(message);
    this.field = field;
  }
}
