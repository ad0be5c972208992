// Record page: start/stop a run, live frame counters from the event stream, campaign checklist.
import { api } from "../lib/api.js";
import { $, fillSummary } from "../lib/dom.js";
import { fixed as fmt } from "../lib/format.js";
import { drawPlot } from "../lib/plot.js";
import { drawSurfaceMap } from "../lib/surfacemap.js";
import { hasControl, on, onLease, onLink, station } from "../lib/station.js";

const msg = (t) => { $("rec-message").textContent = t; };
const PROBE_WINDOW_S = 10;  // the live probe plot shows the last 10 s
const COLOURS = ["#c62828", "#2e7d32", "#6a1b9a", "#ef6c00"];
// starting: the station accepted a run that has not reported yet (its pre-roll): Stop is offered meanwhile
const live = { run: null, t: [], mm: [], names: [], starting: false, limit: 0 };

// The newest surface as a colour map (lib/surfacemap.js: blue trough … red crest on ±the largest |η| seen in this
// run, grey where a node was not measured, x down the flume to the right), drawn from the event's decimated grid.
function drawLiveMap(grid) {
  const cv = $("rec-surface-map");
  if (!grid || !grid.length || !grid[0].length) { drawSurfaceMap(cv, null, 1); return; }
  for (const row of grid) for (const v of row) if (typeof v === "number") live.limit = Math.max(live.limit, Math.abs(v));
  const lim = Math.max(live.limit, 0.1);
  const cells = drawSurfaceMap(cv, grid, lim);
  $("rec-surface-map-cap").textContent = `live surface ${grid.length}×${grid[0].length} nodes: blue −${lim.toFixed(2)} mm … red +${lim.toFixed(2)} mm, x → down the flume, y ↑`;
  cv.dataset.cells = String(cells);
}

function resetLive(run) {
  live.run = run; live.t = []; live.mm = []; live.names = []; live.limit = 0;
  $("rec-time-left").textContent = ""; $("rec-bar").value = 0;
  $("rec-surface").replaceChildren(); drawLiveMap(null); delete $("rec-surface-map").dataset.cells;
  $("rec-surface-map-cap").textContent = "live surface: waiting for the first reconstructed frame";
  drawPlot($("rec-probe-plot"), { series: [], xlabel: "time in the run (s)", ylabel: "η at the probes (mm)" });
}

function onProgress(ev) {
  if (ev.run !== live.run) resetLive(ev.run);
  $("rec-progress").textContent = `frames ${ev.frames_recorded} / ${ev.frames_planned}, dropped ${ev.frames_dropped}, reconstructed ${ev.reconstructed}`;
  $("rec-bar").max = ev.frames_planned || 1; $("rec-bar").value = ev.frames_recorded;
  if (ev.time_left_s != null) $("rec-time-left").textContent = `${ev.time_left_s.toFixed(1)} s left of ${ev.recording_s.toFixed(1)} s`;
  if (ev.probe_t_s && ev.probe_t_s.length) {
    live.names = ev.probe_names || live.names;
    live.t.push(...ev.probe_t_s); live.mm.push(...ev.probe_mm);
    const t0 = live.t[live.t.length - 1] - PROBE_WINDOW_S;
    const keep = live.t.findIndex((t) => t >= t0);
    if (keep > 0) { live.t.splice(0, keep); live.mm.splice(0, keep); }
    drawPlot($("rec-probe-plot"), { xlabel: "time in the run (s)", ylabel: "η at the probes (mm)",
      series: live.names.map((n, k) => ({ x: live.t, y: live.mm.map((v) => v[k]), color: COLOURS[k % 4], label: `${n} (mm)` })) });
  }
  const sf = ev.surface;
  if (sf) {
    const rows = [["η centre", `${fmt(sf.eta_centre_mm)} mm`], ["η min … max", `${fmt(sf.eta_min_mm)} … ${fmt(sf.eta_max_mm)} mm`],
      ["η RMS", `${fmt(sf.eta_rms_mm)} mm`], ["Measured nodes", `${sf.measured_points} of ${sf.points}`],
      ["Surfaces reconstructed", String(sf.surfaces)]];
    fillSummary($("rec-surface"), rows);
    if (sf.eta_grid_mm) drawLiveMap(sf.eta_grid_mm);
  }
}

on("record.progress", ["run", "frames_recorded", "frames_planned", "frames_dropped", "reconstructed", "time_left_s",
  "recording_s", "probe_names", "probe_t_s", "probe_mm", "surface"], onProgress);
on("run", ["run", "state", "reason", "frames_recorded", "frames_planned"], (ev) => {
  if (ev.state !== "recording") live.starting = false;
  buttons();
  if (ev.reason === undefined || ev.state === "recording") return;
  msg(`run ${ev.run} ${ev.state}${ev.reason ? ": " + ev.reason : ""}`);
  if (ev.frames_planned) $("rec-time-left").textContent = `ended: ${ev.frames_recorded} of ${ev.frames_planned} frames`;
});
on("hello", [], () => { live.starting = false; loadPlans(); });
on("wavemaker", ["state"], (ev) => { if (ev.state === "armed") loadPlans(); });
// A run that played the board used up the Wavemaker page's armed plan: reading the wavemaker's state makes the
// station say so (to every page), then the plan list no longer offers it as armed.
on("run", ["state"], (ev) => {
  if (ev.state === "recording") return;
  api("GET", "/api/wavemaker/state").then(loadPlans);
});
onLease(buttons);  // the lease (or who is signed in) changed
onLink(buttons);

// Only the technician holding control records (the station refuses anyone else): nobody is offered a
// button that will be refused; campaigns are planned by technicians and admins. Start while a run records,
// Stop while none does, and either while the link is down (the run's state unknown) would be refused too.
function buttons() {
  const role = station.me ? station.me.role : "";
  const canRecord = role === "technician" && hasControl();
  const recording = station.run.state === "recording" || live.starting;
  $("rec-start").disabled = !(canRecord && station.linkUp && !recording);
  $("camp-next").disabled = $("rec-start").disabled;
  $("rec-stop").disabled = !(canRecord && station.linkUp && recording);
  $("camp-create").disabled = !(role === "technician" || role === "admin");
  $("rec-readonly").hidden = canRecord || !station.me;
  $("rec-readonly").textContent = role === "technician" ? "Take control (header) to record runs."
    : "Read-only: only the technician holding control records runs.";
}

// The plans a recording can play: the Wavemaker page's kept plans (the armed one first choice) and plans/.
const plans = { list: [], touched: false };
async function loadPlans() {
  const r = await api("GET", "/api/record/plans");
  if (!r.ok) { $("rec-plan-info").textContent = `plan list unavailable (${r.status})`; return; }
  plans.list = r.data.plans;
  const sel = $("rec-plan-pick"), was = sel.value;
  const opts = [new Option("none — still water, wavemaker not driven", "")];
  for (const pl of plans.list) {
    const what = pl.parameters && pl.parameters.freq_hz ? `${pl.waveform} ${pl.parameters.freq_hz} Hz` : pl.waveform || "plan";
    const o = new Option(`${pl.armed ? "armed on the Wavemaker page: " : ""}${what}, ${pl.duration_s != null ? pl.duration_s.toFixed(1) + " s" : "?"} — ${pl.path}`, pl.path);
    opts.push(o);
  }
  sel.replaceChildren(...opts);
  const armed = plans.list.find((pl) => pl.armed);
  if (!plans.touched && armed && !$("rec-plan").value) sel.value = armed.path;
  else sel.value = plans.list.some((pl) => pl.path === was) ? was : "";
  pick(false);
}
function pick(byUser) {
  const pl = plans.list.find((x) => x.path === $("rec-plan-pick").value);
  if (byUser) plans.touched = true;
  if (pl) $("rec-plan").value = pl.path; else if (byUser) $("rec-plan").value = "";
  $("rec-plan-info").textContent = pl ? `${pl.total_steps} steps, ${pl.duration_s != null ? pl.duration_s.toFixed(2) : "?"} s of motion (${pl.abs_path})` : "";
  if (pl && byUser && pl.duration_s != null && $("rec-stop-at").value === "duration") {
    $("rec-duration").value = String(Math.ceil(pl.duration_s * 10) / 10);
  }
}
// Reference runs to choose from: the complete runs, newest first (the RAO of this run is taken against it).
async function loadReferences() {
  const r = await api("GET", "/api/runs?state=complete");
  if (!r.ok) return;
  const sel = $("rec-reference"), was = sel.value;
  sel.replaceChildren(new Option("none", ""), ...r.data.runs.slice().reverse().slice(0, 100).map((run) =>
    new Option(`run ${run.id} (${run.session}, ${run.waveform || "still water"}${run.tags && run.tags.length ? ", " + run.tags.join(", ") : ""})`, String(run.id))));
  sel.value = [...sel.options].some((o) => o.value === was) ? was : "";
}
// a run's end moves the campaign on: the checklist shown (and "next") is read again, so the next click records
// the next planned item, not the one just done
on("run", ["state"], (ev) => {
  if (ev.state === "recording") return;
  if (ev.state === "complete") loadReferences();
  if (shownCampaign !== null) reloadCampaign(shownCampaign);
});
let shownCampaign = null;
async function reloadCampaign(id) {
  const r = await api("GET", `/api/campaigns/${id}`);
  if (r.ok && shownCampaign === id) showCampaign(r.data);
}
$("rec-plan-pick").addEventListener("change", () => pick(true));
$("rec-plan-refresh").addEventListener("click", loadPlans);
$("rec-plan").addEventListener("input", () => { plans.touched = true; $("rec-plan-pick").value = plans.list.some((pl) => pl.path === $("rec-plan").value) ? $("rec-plan").value : ""; });
window.addEventListener("hashchange", () => { if (location.hash === "#record") { loadPlans(); loadReferences(); } });
if (location.hash === "#record") loadReferences();
let nextRun = null;
async function start(runId) {
  const body = { session: $("rec-session").value, fps: Number($("rec-fps").value), mode: $("rec-mode").value,
    stop: $("rec-stop-at").value };
  if (body.stop === "duration") body.duration_s = Number($("rec-duration").value);
  else {  // the station computes the reflection-free duration from the session's flume (fields given here are stored)
    const num = (id) => ($(id).value === "" ? null : Number($(id).value));
    if (num("rec-flume-length") !== null) body.flume_length_mm = num("rec-flume-length");
    if (num("rec-roi-x0") !== null || num("rec-roi-x1") !== null) body.roi_x_mm = [num("rec-roi-x0"), num("rec-roi-x1")];
    if (num("rec-depth") !== null) body.depth_mm = num("rec-depth");
  }
  if ($("rec-plan").value) body.plan_path = $("rec-plan").value;
  if ($("rec-body").value) body.body = $("rec-body").value;  // markers on the simulated float (raw frames)
  const tags = $("rec-tags").value.split(",").map((t) => t.trim()).filter(Boolean);
  if (tags.length) body.tags = tags;
  if ($("rec-note").value.trim()) body.note = $("rec-note").value.trim();
  if ($("rec-reference").value && !runId) body.reference_run_id = Number($("rec-reference").value);
  if (runId) body.run_id = runId;
  const r = await api("POST", "/api/record", body);
  if (r.ok && live.run !== r.data.run_id) resetLive(r.data.run_id);
  if (r.ok && station.run.run !== r.data.run_id) { live.starting = true; buttons(); }  // no word of it yet
  if (r.ok) msg(`run ${r.data.run_id} recording…` + (r.data.stop === "reflection"
    ? ` (${r.data.duration_s.toFixed(2)} s: stops when the wall reflection reaches the region)` : ""));
  else msg(`refused (${r.status}): ${r.data && r.data.detail ? JSON.stringify(r.data.detail) : ""}`);
}
$("record-form").addEventListener("submit", (e) => { e.preventDefault(); start(null); });
$("rec-stop-at").addEventListener("change", () => {
  const refl = $("rec-stop-at").value === "reflection";
  $("rec-flume").hidden = !refl; $("rec-duration").disabled = refl;
});
// A floating body is tracked from raw frames: choosing one selects raw mode (the station refuses dots with a body).
$("rec-body").addEventListener("change", () => { if ($("rec-body").value) $("rec-mode").value = "raw"; });
$("camp-next").addEventListener("click", () => { if (nextRun) start(nextRun); });
$("rec-stop").addEventListener("click", async () => {
  const r = await api("POST", "/api/record/stop");
  if (!r.ok) msg(`stop refused (${r.status}): ${r.data ? r.data.detail : ""}`);
});
// A campaign from the page: factor lines "name: level, level" (numbers where they read as numbers).
function factors(text) {
  const out = {};
  for (const line of text.split("\n").map((l) => l.trim()).filter(Boolean)) {
    const at = line.indexOf(":");
    if (at < 1) throw new Error(`"${line}": write name: level, level…`);
    const name = line.slice(0, at).trim();
    const levels = line.slice(at + 1).split(",").map((v) => v.trim()).filter((v) => v !== "")
      .map((v) => (v !== "" && isFinite(Number(v)) ? Number(v) : v));
    if (!levels.length) throw new Error(`factor ${name} has no levels`);
    out[name] = levels;
  }
  return out;
}
$("camp-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  const out = $("camp-create-msg");
  let matrix;
  try {
    matrix = { wave: factors($("camp-wave").value), structure: factors($("camp-structure").value),
      repeats: Number($("camp-repeats").value || 1) };
  } catch (err) { out.textContent = `not created: ${err.message}`; out.className = "bad"; return; }
  const r = await api("POST", "/api/campaigns", { session: $("rec-session").value, name: $("camp-name").value, matrix });
  if (!r.ok) {
    const d = r.data && r.data.detail;
    out.textContent = `not created (${r.status}): ${Array.isArray(d) ? d.map((x) => x.msg).join("; ") : d}`;
    out.className = "bad"; return;
  }
  out.textContent = `campaign ${r.data.id} created: ${r.data.total} runs planned in session ${$("rec-session").value}`;
  out.className = "ok";
  $("camp-id").value = r.data.id;
  showCampaign(r.data);
});
$("camp-load").addEventListener("click", async () => {
  const r = await api("GET", `/api/campaigns/${Number($("camp-id").value)}`);
  if (!r.ok) { $("camp-list").replaceChildren(); $("camp-progress").textContent = r.data ? r.data.detail : "not found"; return; }
  showCampaign(r.data);
});
// Redo a campaign run (an aborted reference, a run that went wrong): planned again, the old one kept.
async function redo(c, runId) {
  const r = await api("POST", `/api/campaigns/${c.id}/runs/${runId}/redo`);
  $("camp-edit-msg").textContent = r.ok ? `run ${runId} planned again as run ${r.data.redo_run_id}` : `redo refused (${r.status}): ${r.data ? r.data.detail : ""}`;
  if (r.ok) showCampaign(r.data);
}
$("camp-edit").addEventListener("submit", async (e) => {
  e.preventDefault();
  const r = await api("PATCH", `/api/campaigns/${Number($("camp-id").value)}`, { name: $("camp-rename").value });
  $("camp-edit-msg").textContent = r.ok ? `renamed: ${r.data.name}` : `not renamed (${r.status}): ${r.data ? r.data.detail : ""}`;
  if (r.ok) showCampaign(r.data);
});
function showCampaign(c) {
  shownCampaign = c.id;
  const list = $("camp-list");
  list.replaceChildren();
  const staff = !!station.me && (station.me.role === "technician" || station.me.role === "admin");
  $("camp-id").value = c.id;
  $("camp-edit").hidden = !staff;
  if (document.activeElement !== $("camp-rename")) $("camp-rename").value = c.name;
  nextRun = c.next ? c.next.run_id : null;
  $("camp-next").hidden = nextRun === null;
  $("camp-progress").textContent = `${c.name}: ${c.done} of ${c.total} complete` +
    (c.next ? `; next: run ${c.next.run_id} (${c.next.role})` : "; all done");
  for (const it of c.items.slice(0, 200)) {
    const li = document.createElement("li");
    li.className = "state-" + it.state;
    const ref = it.reference_run_id ? ` — reference run ${it.reference_run_id}` : "";
    li.textContent = `run ${it.run_id} [${it.state}] ${it.role}: ${JSON.stringify(it.factors)}${ref}` + (it.redone ? " — redone" : "");
    if (staff && !it.redone && (it.state === "aborted" || it.state === "complete")) {
      const b = document.createElement("button");
      b.type = "button"; b.className = "redo"; b.textContent = "Redo"; b.dataset.run = it.run_id;
      b.addEventListener("click", () => redo(c, it.run_id));
      li.append(" ", b);
    }
    list.appendChild(li);
  }
}
