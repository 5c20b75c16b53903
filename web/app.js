// app.js: the viewer's entry point. Wires the sidebar (job list, job form, studies), the
// job view and the study view, and routes on the query string:
//   /             the job list and forms
//   /?job=ID      a job: state, player, plots, downloads
//   /?study=ID    a study: the kernel x closure table and the overlaid curves
// Everything goes through the HTTP API (api.js); nothing is loaded from elsewhere.

import { api, getToken, setToken } from "./api.js";
import { JobList, JobForm } from "./jobs.js";
import { JobView } from "./jobview.js";
import { StudyView, StudyForm } from "./study.js";
import { every } from "./util.js";

const $ = (id) => document.getElementById(id);

function currentRoute() {
  const q = new URLSearchParams(location.search);
  return { job: q.get("job"), study: q.get("study") };
}

/** Goes to a route ({job}, {study} or {}) and records it in the history. */
function navigate(route, { replace = false } = {}) {
  const q = new URLSearchParams();
  const keep = new URLSearchParams(location.search).get("renderer");
  if (route.job) q.set("job", route.job);
  else if (route.study) q.set("study", route.study);
  if (keep) q.set("renderer", keep);
  const url = `${location.pathname}${q.toString() ? `?${q}` : ""}`;
  if (replace) history.replaceState(null, "", url);
  else history.pushState(null, "", url);
  show(route);
}

const jobList = new JobList({
  list: $("job-list"), empty: $("job-list-empty"), more: $("jobs-more"), filter: $("jobs-filter"),
  studyList: $("study-list"), studyEmpty: $("study-list-empty"),
}, { navigate });
// ?renderer=webgl or ?renderer=2d forces a renderer (default: WebGL on a GPU, else 2D).
const rendererParam = new URLSearchParams(location.search).get("renderer");
const renderer = ["webgl", "2d"].includes(rendererParam) ? rendererParam : "auto";
const jobView = new JobView($("job-view"), { onJob: (job) => jobList.update(job), navigate, renderer });
const studyView = new StudyView($("study-view"), { navigate });
const jobForm = new JobForm($("job-form"), {
  onSubmitted: (job) => { jobList.poke(); navigate({ job: job.id }); },
});
const studyForm = new StudyForm($("study-form"), {
  onSubmitted: (study) => { jobList.poke(); navigate({ study: study.id }); },
});

let shown = { job: null, study: null };
function show(route) {
  const welcome = $("welcome");
  if (route.job) {
    studyView.hide();
    welcome.hidden = true;
    if (shown.job !== route.job) jobView.open(route.job);
    document.title = `Job ${route.job.slice(0, 8)} \u2013 MPS dam break viewer`;
  } else if (route.study) {
    jobView.hide();
    welcome.hidden = true;
    if (shown.study !== route.study) studyView.open(route.study);
    document.title = `Study ${route.study.slice(0, 8)} \u2013 MPS dam break viewer`;
  } else {
    jobView.hide();
    studyView.hide();
    welcome.hidden = false;
    document.title = "MPS dam break viewer";
  }
  shown = { job: route.job || null, study: route.study || null };
  document.body.classList.toggle("has-view", Boolean(shown.job || shown.study));
  jobList.select(shown.job);
  jobList.selectStudy(shown.study);
}

window.addEventListener("popstate", () => show(currentRoute()));

// Keyboard: Space plays or pauses, arrows step, Home / End jump (unless typing in a field).
document.addEventListener("keydown", (e) => {
  if ($("job-view").hidden || e.altKey || e.ctrlKey || e.metaKey) return;
  const target = e.target;
  const tag = target && target.tagName;
  if (tag === "INPUT" || tag === "SELECT" || tag === "TEXTAREA" || (target && target.isContentEditable)) {
    if (!(tag === "INPUT" && target.type === "range" && e.key === " ")) return;
  }
  if (tag === "BUTTON" && (e.key === " " || e.key === "Enter")) return;  // the button's own action
  if (tag === "A" && e.key === "Enter") return;
  const player = jobView.player;
  switch (e.key) {
    case " ": case "k": player.toggle(); break;
    case "ArrowRight": player.step(1); break;
    case "ArrowLeft": player.step(-1); break;
    case "Home": player.seek(0); break;
    case "End": player.seek(player.times.length - 1); break;
    default: return;
  }
  e.preventDefault();
});

// The API token (only for servers started with MPS_API_TOKEN).
const tokenInput = $("token-input");
tokenInput.value = getToken();
tokenInput.addEventListener("change", () => setToken(tokenInput.value.trim()));
$("token-form").addEventListener("submit", (e) => { e.preventDefault(); setToken(tokenInput.value.trim()); });

async function health() {
  const el = $("health");
  try {
    const hth = await api.health();
    el.textContent = `${hth.running} running \u00b7 ${hth.queued} queued \u00b7 ${hth.workers} workers \u00b7 v${hth.version}`;
    el.classList.remove("down");
  } catch (err) {
    el.textContent = `server unreachable: ${err.message}`;
    el.classList.add("down");
  }
}

async function start() {
  health();
  every(5000, health);
  jobList.start();
  show(currentRoute());
  try {
    const presets = await api.presets();
    jobForm.setPresets(presets);
    studyForm.setPresets(presets);
  } catch (err) {
    $("job-form-error").textContent = `Presets unavailable: ${err.message}`;
    $("job-form-error").hidden = false;
  }
}

window.mpsViewer = { jobView, studyView, jobList, navigate };  // for tests and the console
start();
