// Wavemaker page: waveform entry, the rig's limits beside the inputs, a plan checked by the server as
// the user types (preview of plunger motion, planned steps and predicted wave, or the refusal naming
// the limit, the value and the first time it is exceeded), then arm / start / stop for the technician
// holding control.  Run state comes from the station's "wavemaker" events.
import { api, formatDetail } from "../lib/api.js";
import { $, fillSummary } from "../lib/dom.js";
import { sig as fmt } from "../lib/format.js";
import { drawPlot } from "../lib/plot.js";
import { hasControl, isTech, on, onLease, onLink, station } from "../lib/station.js";

const NUM = ["freq_hz", "amp_mm", "wave_height_mm", "cycles", "ramp_cycles", "hs_mm", "tp_s", "gamma", "duration_s", "seed"];
const INT = new Set(["cycles", "ramp_cycles", "seed"]);
const LIMIT_INPUT = { max_frequency_hz: "freq_hz", max_speed_mm_s: "amp_mm", max_accel_mm_s2: "amp_mm",
  travel_max_mm: "amp_mm", travel_min_mm: "amp_mm", max_step_rate_hz: "amp_mm" };
const wm = { limits: null, csvId: null, seq: 0, timer: null, lastOk: false, lastBody: "", run: { state: "idle" }, filled: false };
const canEdit = () => isTech();
const canRun = () => canEdit() && hasControl();

function tokens() {
  const t = $("wm-type").value;
  const out = new Set([t]);
  if (t === "regular") out.add($("wm-amp-mode").value === "amp" ? "regular-amp" : "regular-height");
  return out;
}

function showFields() {
  const tk = tokens();
  document.querySelectorAll("#wm-form [data-for]").forEach((el) => {
    el.hidden = !el.dataset.for.split(" ").some((k) => tk.has(k));
  });
}

function body() {
  const b = { type: $("wm-type").value, method: $("wm-method").value };
  for (const k of NUM) {
    const el = $("wm-" + k);
    if (el.closest("label").hidden || el.value.trim() === "") continue;
    b[k] = INT.has(k) ? parseInt(el.value, 10) : Number(el.value);
  }
  if (!$("wm-transfer").closest("label").hidden) b.transfer = $("wm-transfer").value;
  if (b.type === "csv" && wm.csvId) b.csv_id = wm.csvId;
  return b;
}

function fill(req) {
  if (!req) return;
  $("wm-type").value = req.type;
  if (req.type === "regular") $("wm-amp-mode").value = req.amp_mm != null ? "amp" : "height";
  for (const k of NUM) if (req[k] != null) $("wm-" + k).value = req[k];
  if (req.method) $("wm-method").value = req.method;
  if (req.transfer) $("wm-transfer").value = req.transfer;
  if (req.csv_id) wm.csvId = req.csv_id;
  showFields();
}

function renderLimits() {
  const L = wm.limits;
  if (!L) return;
  const rows = [["Frequency", `≤ ${L.max_frequency_hz} Hz`], ["Plunger speed", `≤ ${L.max_speed_mm_s} mm/s`],
    ["Acceleration", `≤ ${L.max_accel_mm_s2} mm/s²`], ["Travel", `${L.travel_min_mm} … ${L.travel_max_mm} mm`],
    ["Step rate", `≤ ${L.max_step_rate_hz} Hz`], ["Micro-step", `${fmt(L.step_mm)} mm (×${L.microstepping}, lead ${L.lead_mm_per_rev} mm)`],
    ["Water depth", `${L.depth_mm} mm`]];
  fillSummary($("wm-limits"), rows);
  $("lim-freq_hz").textContent = `max ${L.max_frequency_hz} Hz`;
  const f = Number($("wm-freq_hz").value);
  if (f > 0) {
    const w = 2 * Math.PI * f;
    const amax = Math.min(L.travel_max_mm / 2, L.max_speed_mm_s / w, L.max_accel_mm_s2 / (w * w));
    $("lim-amp_mm").textContent = `about ≤ ${fmt(amax, 3)} mm at ${fmt(f)} Hz (travel ${L.travel_max_mm} mm, speed ${L.max_speed_mm_s} mm/s, accel ${L.max_accel_mm_s2} mm/s²)`;
  } else $("lim-amp_mm").textContent = "";
  $("lim-wave_height_mm").textContent = "through the transfer to the plunger; its motion is checked against the limits";
}

// The plot always belongs to the request in the form: data-request names the request it was drawn for
// ("" while none is), and it is cleared the moment the form asks something else.
function plot(pv, refusal, forRequest = "") {
  $("wm-plot").dataset.request = pv ? forRequest : "";
  if (!pv) { drawPlot($("wm-plot"), { series: [] }); return; }
  const series = [{ x: pv.t_s, y: pv.plunger_mm, color: "#0b5cad", label: "plunger x(t) (mm)" }];
  if (pv.planned_mm) series.push({ x: pv.t_s, y: pv.planned_mm, color: "#8a939e", width: 1, dash: [3, 2], label: "planned steps" });
  series.push({ x: pv.t_s, y: pv.eta_mm, color: "#1d7a35", label: "predicted wave η (mm)" });
  const L = wm.limits || {};
  const spec = { series, xlabel: "time from motion start (s)", ylabel: "mm",
    hlines: [{ y: L.travel_max_mm, label: "travel max" }, { y: L.travel_min_mm, label: "travel min" }] };
  if (refusal && refusal.t_s != null) spec.vlines = [{ x: refusal.t_s, label: `${refusal.limit} exceeded at t = ${fmt(refusal.t_s, 5)} s` }];
  drawPlot($("wm-plot"), spec);
}

function summary(s) {
  const L = wm.limits || {};
  const of = (v, lim, unit) => `${fmt(v)}${lim != null ? " of " + lim : ""} ${unit}`;
  const rows = s ? [["Plan", `${s.segments} segments, ${s.total_steps} steps, ${fmt(s.duration_s, 6)} s`],
    ["Method", s.method], ["Peak speed", of(s.speed_max_mm_s, L.max_speed_mm_s, "mm/s")],
    ["Peak acceleration", of(s.accel_max_mm_s2, L.max_accel_mm_s2, "mm/s²")],
    ["Travel used", `${fmt(s.position_min_mm)} … ${fmt(s.position_max_mm)} mm` + (L.travel_min_mm != null ? ` of ${L.travel_min_mm} … ${L.travel_max_mm} mm` : "")],
    ["Peak step rate", of(s.step_rate_max_hz, L.max_step_rate_hz, "Hz")]] : [];
  if (s && s.period_error_max) rows.push(["Period error", s.period_error_max]);
  if (s && s.amplitude_mm) rows.push(["Amplitude", `${s.amplitude_mm.planned} mm planned (${s.amplitude_mm.requested} asked)`]);
  fillSummary($("wm-summary"), rows);
}

async function check() {
  const b = body();
  const text = JSON.stringify(b);
  const seq = ++wm.seq;
  document.querySelectorAll("#wm-form input").forEach((el) => el.removeAttribute("aria-invalid"));
  if (b.type === "csv" && !b.csv_id) { setCheck("choose a CSV file with columns t_s,x_mm", false); plot(null); summary(null); return; }
  if ($("wm-plot").dataset.request !== text) { plot(null); summary(null); setCheck("checking…", false); }
  let r;
  try { r = await api("POST", "/api/wavemaker/plan", b); }
  catch (e) { r = { ok: false, status: 0, data: { detail: `the station did not answer (${e.message})` } }; }
  if (seq !== wm.seq) return;  // a newer request is under way
  wm.lastBody = text;
  wm.lastOk = r.ok;
  if (r.ok) {
    setCheck("Within the rig's limits", true);
    plot(r.data.preview, null, text); summary(r.data.summary);
  } else {
    const d = r.data ? r.data.detail : `HTTP ${r.status}`;
    setCheck(formatDetail(d) + (d && d.peak_value != null ? ` (the motion asked reaches ${fmt(d.peak_value)} ${d.unit})` : ""), false);
    if (d && d.limit) {
      const inp = $("wm-" + (LIMIT_INPUT[d.limit] === "amp_mm" && $("wm-amp_mm").closest("label").hidden
        ? (b.type === "jonswap" ? "hs_mm" : "wave_height_mm") : LIMIT_INPUT[d.limit] || "amp_mm"));
      if (inp) inp.setAttribute("aria-invalid", "true");
    } else if (Array.isArray(d)) {
      d.forEach((e) => { const inp = $("wm-" + e.loc[e.loc.length - 1]); if (inp) inp.setAttribute("aria-invalid", "true"); });
    }
    plot(d && d.preview, d, text); summary(null);
  }
  buttons();
}

function setCheck(text, ok) {
  const el = $("wm-check");
  el.textContent = text;
  el.className = ok ? "ok" : "bad";
}

function schedule() {
  showFields(); renderLimits();
  if ($("wm-plot").dataset.request && $("wm-plot").dataset.request !== JSON.stringify(body())) {
    plot(null); summary(null); setCheck("checking…", false);
  }
  clearTimeout(wm.timer);
  wm.timer = setTimeout(check, 250);
  buttons();
}

function buttons() {
  const s = station.linkUp ? wm.run.state : "unknown";
  const running = s === "running";
  const current = JSON.stringify(body());
  $("wm-arm").disabled = !(canRun() && wm.lastOk && wm.lastBody === current && !running);
  $("wm-start").disabled = !(canRun() && s === "armed" && JSON.stringify(wm.run.request ? cleanReq(wm.run.request) : {}) === JSON.stringify(cleanReq(body())));
  $("wm-stop").disabled = !(canRun() && (running || s === "armed"));
  $("wm-home").disabled = !(canRun() && !running && s !== "homing" && s !== "unknown");
  $("wm-readonly").hidden = canEdit() || !station.me;
  document.querySelectorAll("#wm-form input, #wm-form select").forEach((el) => { el.disabled = !canEdit(); });
}

// The armed request as the server echoes it (all fields) vs the form's (only the visible ones).
function cleanReq(r) {
  const out = {};
  for (const [k, v] of Object.entries(r)) if (v !== null && v !== undefined) out[k] = v;
  const defaults = { cycles: 3, ramp_cycles: 0, gamma: 3.3, seed: 1, method: "step-time", transfer: "table" };
  for (const [k, v] of Object.entries(defaults)) if (out[k] === undefined) out[k] = v;
  return Object.keys(out).sort().reduce((o, k) => { o[k] = out[k]; return o; }, {});
}

// About how long the plan still plays: its duration (board seconds, over the board's time scale) times the share
// of steps still to come (no clock shared with the station needed).
function timeLeft(s, done, total) {
  const d = s.summary && s.summary.duration_s;
  if (!total || typeof d !== "number") return "";
  return `; about ${Math.max(0, (d / (s.time_scale || 1)) * (1 - done / total)).toFixed(0)} s left`;
}

function renderRun(s) {
  if (s.rev !== undefined && wm.run.rev !== undefined && s.rev < wm.run.rev) return;  // an older snapshot
  wm.run = s;
  const total = s.summary ? s.summary.total_steps : 0;
  const done = s.executed_steps || 0;
  $("wm-progress").max = total || 1;
  $("wm-progress").value = s.state === "done" ? total : done;
  let text = s.state;
  if (s.state === "running") text = `running: ${done} / ${total} steps${timeLeft(s, done, total)}`;
  else if (s.state === "done") text = `done: ${done} / ${total} steps`;
  else if (s.state === "armed") text = "armed — press Start";
  else if (s.state === "homing") text = "homing…";
  $("wm-state").textContent = text;
  $("wm-plan-path").textContent = s.plan_path ? `Plan kept: ${s.plan_path}` : "";
  const msg = $("wm-message");
  msg.textContent = s.state === "running" || s.state === "armed" ? "" : (s.message || "");
  msg.className = s.state === "failed" || (s.state === "stopped" && !/by the user/.test(s.message || "")) ? "bad" : "";
  if (!canEdit() && s.request && (!wm.filled || s.state !== "idle")) { fill(s.request); wm.filled = true; schedule(); }
  buttons();
}

async function act(path, b) {
  const r = await api("POST", path, b);
  if (!r.ok) {
    const m = $("wm-message");
    m.textContent = `${path.split("/").pop()} refused: ${formatDetail(r.data ? r.data.detail : r.status)}`;
    m.className = "bad";
  } else if (r.data && r.data.state) renderRun(r.data);
  return r;
}

$("wm-arm").addEventListener("click", () => act("/api/wavemaker/arm", body()));
$("wm-start").addEventListener("click", () => act("/api/wavemaker/start"));
$("wm-stop").addEventListener("click", () => act("/api/wavemaker/stop"));
$("wm-home").addEventListener("click", () => act("/api/wavemaker/home"));
$("wm-form").addEventListener("input", schedule);
$("wm-form").addEventListener("change", (e) => { if (e.target.id !== "wm-csv") schedule(); });
$("wm-form").addEventListener("submit", (e) => e.preventDefault());
$("wm-csv").addEventListener("change", async () => {
  const f = $("wm-csv").files[0];
  if (!f) return;
  const r = await api("POST", "/api/wavemaker/csv", { filename: f.name, text: await f.text() });
  if (r.ok) { wm.csvId = r.data.csv_id; $("wm-csv-info").textContent = `${f.name}: ${fmt(r.data.duration_s)} s`; }
  else { wm.csvId = null; $("wm-csv-info").textContent = formatDetail(r.data ? r.data.detail : r.status); }
  schedule();
});
// The job's state as the station publishes it (the same shape as GET /api/wavemaker/state).
on("wavemaker", ["state", "rev", "summary", "executed_steps", "plan_path", "message", "request", "time_scale"], renderRun);
on("hello", [], () => { wm.run = { state: "unknown" }; refresh(); });  // the station as it is now
onLease(buttons);

async function refresh() {
  const [lim, st] = await Promise.all([api("GET", "/api/wavemaker/rig"), api("GET", "/api/wavemaker/state")]);
  if (lim.ok) wm.limits = lim.data.limits;
  if (st.ok) renderRun(st.data);
  schedule();
}
onLink((up) => { if (!up) { $("wm-state").textContent = "unknown (link lost)"; buttons(); } });
// A recording (Record page) that plays the board uses up an armed plan: the station says so when its state is read
// (GET /api/wavemaker/state), so the page reads it when a run starts or ends, and when it is shown.
let lastRun = "";
on("run", ["run", "state"], (ev) => {
  const key = `${ev.run}:${ev.state}`;
  if (key === lastRun) return;  // progress events of the same run state
  lastRun = key;
  api("GET", "/api/wavemaker/state").then((r) => { if (r.ok) renderRun(r.data); });
});
// the canvas has its size only once the page is shown
window.addEventListener("hashchange", () => {
  if (location.hash !== "#wavemaker") return;
  schedule();
  api("GET", "/api/wavemaker/state").then((r) => { if (r.ok) renderRun(r.data); });
});
showFields();
