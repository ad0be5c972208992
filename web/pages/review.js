// Review page: run metadata (a table), elevation and probe time series (uPlot), maps (server-drawn matplotlib
// PNGs), comments, downloads, a comparison overlaid on the same time axis (cursors synced with the series plot),
// campaign pairs (a run and its reference: RAO in two clicks), the motion-capture panel only for runs of a
// floating body, the run's surface played back here (a colour map with Play and a time slider, the time as a line on
// the series plots) and animated in the 3D view.
import { api } from "../lib/api.js";
import { $, cell } from "../lib/dom.js";
import { sig } from "../lib/format.js";
import { drawPlot, setVlines } from "../lib/plot.js";
import { on } from "../lib/station.js";
import { drawSurfaceMap } from "../lib/surfacemap.js";
import { openMotion } from "./motion.js";

const SYNC = "review-time";  // the series and comparison plots share one cursor (same time axis)
let current = null;
const MAPS = { amplitude: "rv-amp", phase: "rv-phase", xtz: "rv-xtz", rao: "rv-rao" };
// Elevation at the centre node and the probes against time, one uPlot chart (drawPlot, lib/plot.js).
function plot(s) {
  const colours = ["#c62828", "#2e7d32", "#6a1b9a", "#ef6c00"];
  const series = [{ x: s.t, y: s.eta_centre, color: "#1565c0", label: "η centre node (mm)" },
    ...Object.entries(s.probes).map(([name, v], k) => ({ x: s.probe_t, y: v, color: colours[k % 4], label: `${name} (mm)` }))];
  drawPlot($("rv-plot"), { series, xlabel: "time (s)", ylabel: "η (mm)", sync: SYNC });
}
// The run's metadata as label / value rows (what a reader asks first: what was run, how it went).
const UNITS = { freq_hz: "Hz", amp_mm: "mm", wave_height_mm: "mm", hs_mm: "mm", tp_s: "s", duration_s: "s",
  ramp_s: "s", depth_mm: "mm", stroke_mm: "mm" };
function params(plan) {
  let p = plan && plan.parameters;
  if (typeof p === "string") { try { p = JSON.parse(p); } catch (e) { return p; } }
  if (!p || typeof p !== "object") return "";
  return Object.entries(p).map(([k, v]) => `${k.replace(/_(hz|mm|s)$/, "")} ${typeof v === "number" ? sig(v) : v}${UNITS[k] ? " " + UNITS[k] : ""}`).join(", ");
}
function metaRows(run) {
  const rows = [["Run", `${run.id} in session ${run.session}`],
    ["State", run.state + (run.reason ? ` — ${run.reason}` : "")],
    ["Frames", `${run.frames_recorded} recorded, ${run.frames_dropped} dropped`],
    ["Recording", `${run.duration_s != null ? sig(run.duration_s) + " s" : "?"} at ${sig(run.fps)} fps, ${run.mode} mode`],
    ["Started", run.started ? run.started.replace("T", " ").replace(/\.\d+Z$/, " UTC") : "—"],
    ["Ended", run.ended ? run.ended.replace("T", " ").replace(/\.\d+Z$/, " UTC") : "—"],
    ["Wave", run.waveform ? `${run.waveform}${params(run.plan) ? ": " + params(run.plan) : ""}` : "none (still water)"]];
  if (run.campaign_id) rows.push(["Campaign", `campaign ${run.campaign_id}, ${run.role || "run"}` +
    (run.factors && Object.keys(run.factors).length ? ` (${Object.entries(run.factors).map(([k, v]) => `${k} ${v}`).join(", ")})` : "")]);
  if (run.reference_run_id) rows.push(["Reference run", String(run.reference_run_id)]);
  rows.push(["Operator", run.operator || "—"], ["Tags", (run.tags || []).join(", ") || "—"]);
  for (const [name, c] of Object.entries(run.camera_settings || {})) {
    rows.push([`Camera ${name}`, `${c.width_px}×${c.height_px} px, exposure ${sig(c.exposure_us)} µs, gain ${sig(c.gain_db)} dB, ` +
      `${c.trigger || ""} trigger${c.simulated ? " (simulated)" : ""}`]);
  }
  // products: name → file (relative to the run's folder), as sessions/archive/index.py stores them
  rows.push(["Products", Object.keys(run.products || {}).join(", ") || "—"], ["Folder", run.directory || "—"]);
  return rows;
}
function showMeta(run) {
  const body = $("rv-meta-table").tBodies[0];
  body.replaceChildren();
  for (const [k, v] of metaRows(run)) {
    const tr = document.createElement("tr");
    const th = document.createElement("th"); th.scope = "row"; th.textContent = k; tr.appendChild(th);
    cell(tr, v); body.appendChild(tr);
  }
  $("rv-meta-table").hidden = false;
}
// Maps: PNG figures drawn on the station by matplotlib (GET /api/runs/{id}/maps/{kind}.png), each asked for
// once: the picture when there is one, else the refusal's reason (no products, no reference run) in the caption.
function maps(id) {
  for (const [kind, imgId] of Object.entries(MAPS)) {
    const img = $(imgId), cap = $(`${imgId}-cap`), title = cap.dataset.title;
    cap.textContent = `${title}: loading…`;
    (async () => {
      let r;
      try { r = await fetch(`/api/runs/${id}/maps/${kind}.png`, { credentials: "same-origin" }); }
      catch (e) { if (current === id) cap.textContent = `${title}: the station did not answer`; return; }
      if (current !== id) return;  // another run was opened meanwhile
      if (r.ok) {
        const blob = await r.blob();
        if (current !== id) return;
        if (img.dataset.blob) URL.revokeObjectURL(img.dataset.blob);
        img.dataset.blob = URL.createObjectURL(blob);
        img.src = img.dataset.blob; img.hidden = false; cap.textContent = title;
      } else {
        let d = null;
        try { d = (await r.json()).detail; } catch (e) { d = null; }
        if (current !== id) return;
        img.hidden = true; cap.textContent = `${title}: ${d || `unavailable (${r.status})`}`;
      }
    })();
  }
}
// Surface playback: the run's reconstructed surface (GET /api/runs/{id}/surface, decimated by the station to at
// most PLAY_FRAMES frames) as a colour map seen from above, one frame at a time: Play runs it at the run's own pace
// (times the speed) and stops on the last frame; the slider picks a frame (and keeps playing from there when
// playing). The frame's time is a line on the series and comparison plots, and the frame number goes into "Frame"
// so "Show in the 3D view" opens the same moment.
const PLAY_FRAMES = 300;
const TIME_LINE = "#111";
const play = { run: null, s: null, i: 0, playing: false, raf: 0, wallStart: 0, runStart: 0 };
function timeLine(t) {
  const v = t === null ? [] : [{ x: t, color: TIME_LINE, label: `t = ${t.toFixed(2)} s` }];
  setVlines($("rv-plot"), v); setVlines($("rv-compare-plot"), v);
}
function showFrame(i) {
  const s = play.s;
  if (!s) return;
  play.i = Math.max(0, Math.min(s.times_s.length - 1, i));
  const t = s.times_s[play.i], cv = $("rv-surface-map");
  drawSurfaceMap(cv, s.eta_mm[play.i], s.limit_mm);
  cv.dataset.frame = String(play.i); cv.dataset.t = String(t);
  $("rv-time").value = String(play.i);
  $("rv-time-label").textContent = `t = ${t.toFixed(2)} s of ${s.times_s[s.times_s.length - 1].toFixed(2)} s`;
  $("rv-frame").value = String(play.i * s.frame_step);  // the 3D view opens at the same frame
  timeLine(t);
}
function setPlaying(on) {
  play.playing = on;
  cancelAnimationFrame(play.raf);
  $("rv-play-button").textContent = on ? "Pause" : "Play";
  if (!on) return;
  play.wallStart = performance.now(); play.runStart = play.s.times_s[play.i];
  play.raf = requestAnimationFrame(tick);
}
function tick(now) {
  if (!play.playing || !play.s) return;
  const ts = play.s.times_s, t = play.runStart + (now - play.wallStart) / 1000 * Number($("rv-speed").value);
  let i = play.i;
  while (i + 1 < ts.length && ts[i + 1] <= t) i++;
  if (i !== play.i) showFrame(i);
  if (i >= ts.length - 1) { setPlaying(false); return; }  // the end: stays on the last frame
  play.raf = requestAnimationFrame(tick);
}
function clearPlayback() {
  setPlaying(false);
  play.run = null; play.s = null; play.i = 0;
  $("rv-play").hidden = true; $("rv-play-body").hidden = true; $("rv-play-status").textContent = "";
  const cv = $("rv-surface-map");
  drawSurfaceMap(cv, null, 1); delete cv.dataset.frame; delete cv.dataset.t;
  $("rv-surface-cap").textContent = "";
}
async function loadPlayback(id) {
  $("rv-play").hidden = false;
  $("rv-play-status").textContent = "loading the surface…";
  const r = await api("GET", `/api/runs/${id}/surface?max_frames=${PLAY_FRAMES}`);
  if (current !== id) return;  // another run was opened meanwhile
  if (!r.ok) { $("rv-play-status").textContent = r.data && r.data.detail ? r.data.detail : `no surface (${r.status})`; return; }
  const s = r.data, n = s.times_s.length;
  play.run = id; play.s = s;
  const xs = s.x_mm.filter((v) => v !== null), ys = s.y_mm.filter((v) => v !== null);
  const span = (v) => (v.length > 1 ? Math.max(...v) - Math.min(...v) : 0);
  const cv = $("rv-surface-map");
  cv.height = span(xs) > 0 && span(ys) > 0 ? Math.round(Math.max(120, Math.min(400, cv.width * span(ys) / span(xs)))) : 300;
  $("rv-time").max = String(n - 1);
  const ext = (v) => (v.length ? `${sig(Math.min(...v))} … ${sig(Math.max(...v))} mm` : "?");
  $("rv-surface-cap").textContent = `η from above: x → down the flume ${ext(xs)}, y ↑ ${ext(ys)}; blue −${s.limit_mm} mm … ` +
    `red +${s.limit_mm} mm, grey not measured; ${n} of ${s.frames_total} frames` +
    (s.node_step > 1 ? `, every ${s.node_step}th node` : "");
  $("rv-play-status").textContent = "";
  $("rv-play-body").hidden = false;
  showFrame(0);
}
$("rv-play-button").addEventListener("click", () => {
  if (!play.s) return;
  if (!play.playing && play.i >= play.s.times_s.length - 1) showFrame(0);  // Play at the end starts again
  setPlaying(!play.playing);
});
$("rv-time").addEventListener("input", () => {
  showFrame(Number($("rv-time").value));
  if (play.playing) setPlaying(true);  // keep playing from the frame picked
});
$("rv-speed").addEventListener("change", () => { if (play.playing) setPlaying(true); });
async function comments(id) {
  const r = await api("GET", `/api/runs/${id}/comments`);
  const ul = $("rv-comments");
  ul.replaceChildren();
  if (!r.ok) return;
  for (const c of r.data.comments) {
    const li = document.createElement("li");
    li.textContent = `${c.at} ${c.user}: ${c.text}`;
    ul.appendChild(li);
  }
}
// Nothing of the run shown before stays on screen once another is asked for: metadata, plot, maps,
// downloads, comments and the motion panel are cleared first (and stay cleared when it does not exist).
function clear() {
  current = null;
  clearPlayback();
  $("rv-meta").textContent = "";
  $("rv-meta-table").tBodies[0].replaceChildren(); $("rv-meta-table").hidden = true;
  drawPlot($("rv-compare-plot"), { series: [], xlabel: "time (s)", ylabel: "η centre (mm)", sync: SYNC });
  $("rv-compare-plot").hidden = true; $("rv-rao3d").hidden = true;
  drawPlot($("rv-plot"), { series: [], xlabel: "time (s)", ylabel: "η (mm)" });
  $("rv-plot").dataset.run = "";
  for (const imgId of Object.values(MAPS)) {
    const img = $(imgId), cap = $(`${imgId}-cap`);
    img.removeAttribute("src"); img.hidden = true; cap.textContent = cap.dataset.title;
    if (img.dataset.blob) { URL.revokeObjectURL(img.dataset.blob); delete img.dataset.blob; }
  }
  $("rv-downloads").replaceChildren();
  $("rv-comments").replaceChildren();
  $("rv-show3d-result").textContent = "";
  $("rv-compare-result").textContent = "";
  $("mc-body").hidden = true; $("mc-status").textContent = "Open a run to see its markers.";
}
async function open(id) {
  clear();
  const r = await api("GET", `/api/runs/${id}`);
  if (!r.ok) { $("rv-meta").textContent = `run ${id}: ${r.data && r.data.detail ? r.data.detail : "not found"} (${r.status})`; return; }
  current = id;
  $("rv-meta").textContent = `run ${id}: ${r.data.state}`;
  showMeta(r.data);
  $("rv-rao3d").hidden = !r.data.reference_run_id;
  // the motion-capture panel is for runs of a floating body (markers, no water surface reconstructed)
  const surfaceRun = "surface" in (r.data.products || {});  // products: name → file
  $("rv-motion").hidden = surfaceRun;
  const dl = $("rv-downloads");
  dl.replaceChildren(document.createTextNode("Downloads: "));
  for (const f of ["netcdf", "csv", "png", "rrd"]) {
    const a = document.createElement("a");
    a.href = `/api/runs/${id}/export/${f}`; a.textContent = f; a.className = "download";
    dl.append(a, " ");
  }
  const s = await api("GET", `/api/runs/${id}/series`);
  if (current !== id) return;  // another run was asked for meanwhile
  if (s.ok) { plot(s.data); $("rv-plot").dataset.run = String(id); }
  maps(id);
  if (surfaceRun) loadPlayback(id);
  else openMotion(id);  // the motion-capture panel (pages/motion.js)
  if (r.data.reference_run_id) {  // a campaign run: overlaid on its reference at once
    $("rv-other").value = String(r.data.reference_run_id);
    compare();
  }
  await comments(id);
}
export const openRun = open;
// A run's products (surface, maps, probe series) are made after it ends, in their own process and maybe while the
// next run records: a run opened before they came is opened again when the station says they are made.
on("run.products", ["run"], (ev) => { if (current === ev.run) open(ev.run); });
$("rv-show3d").addEventListener("click", async () => {
  if (current === null) return;
  const r = await api("POST", `/api/runs/${current}/view?frame=${Number($("rv-frame").value)}`);
  $("rv-show3d-result").textContent = r.ok
    ? `shown: ${r.data.frames || 1} frames to play — open the 3D view page (time slider and Play there)`
    : `refused: ${r.data ? r.data.detail : r.status}`;
});
$("rv-rao3d").addEventListener("click", async () => {
  if (current === null) return;
  const r = await api("POST", `/api/runs/${current}/view?what=rao`);
  $("rv-show3d-result").textContent = r.ok ? "RAO map shown — open the 3D view page" : `refused: ${r.data ? r.data.detail : r.status}`;
});
$("rv-open").addEventListener("click", () => open(Number($("rv-run").value)));
// Two runs on one time axis: η at the centre node of each, overlaid (cursor synced with the series plot above).
async function compare() {
  const b = Number($("rv-run").value), a = Number($("rv-other").value);
  const r = await api("GET", `/api/compare?a=${a}&b=${b}`);
  if (Number($("rv-run").value) !== b || Number($("rv-other").value) !== a) return;  // asked again meanwhile
  const amp = (v) => (typeof v === "number" ? `${v.toFixed(3)} mm` : "—");
  $("rv-compare-result").textContent = r.ok
    ? `amplitude run ${r.data.b.run.id}: ${amp(r.data.b.series.amplitude_mm)}, run ${r.data.a.run.id}: ` +
      `${amp(r.data.a.series.amplitude_mm)}, ratio ${typeof r.data.amplitude_ratio === "number" ? r.data.amplitude_ratio.toFixed(3) : "—"}`
    : `compare refused: ${r.data ? r.data.detail : r.status}`;
  $("rv-compare-plot").hidden = !r.ok;
  if (!r.ok) return;
  drawPlot($("rv-compare-plot"), { xlabel: "time (s)", ylabel: "η centre (mm)", sync: SYNC, series: [
    { x: r.data.b.series.t, y: r.data.b.series.eta_centre, color: "#1565c0", label: `run ${r.data.b.run.id} (mm)` },
    { x: r.data.a.series.t, y: r.data.a.series.eta_centre, color: "#c62828", label: `run ${r.data.a.run.id} (mm)`, dash: [6, 4] }] });
  $("rv-compare-plot").dataset.runs = `${b},${a}`;
  if (play.s) timeLine(play.s.times_s[play.i]);  // the playback's time line on the new plot too
}
$("rv-compare").addEventListener("click", compare);
// Campaign pairs: every run that names a reference run (made by a campaign on the Record page). Picking one
// opens it with its reference as the comparison: its RAO map shows with the other maps.
async function loadPairs() {
  const r = await api("GET", "/api/runs");
  if (!r.ok) return;
  const byId = new Map(r.data.runs.map((x) => [x.id, x]));
  const sel = $("rv-pair"), was = sel.value;
  const opts = [new Option("— pick a run and its reference —", "")];
  for (const run of r.data.runs.filter((x) => x.reference_run_id && x.state === "complete")) {
    const ref = byId.get(run.reference_run_id);
    const f = run.factors && Object.keys(run.factors).length ? ` (${Object.entries(run.factors).map(([k, v]) => `${k} ${v}`).join(", ")})` : "";
    opts.push(new Option(`run ${run.id}${f} vs reference run ${run.reference_run_id}` +
      (ref ? ` [${ref.state}]` : "") + (run.campaign_id ? ` — campaign ${run.campaign_id}` : ""), `${run.id}:${run.reference_run_id}`));
  }
  sel.replaceChildren(...opts);
  sel.value = [...sel.options].some((o) => o.value === was) ? was : "";
}
$("rv-pair").addEventListener("change", () => {
  const [b, a] = $("rv-pair").value.split(":").map(Number);
  if (!b) return;
  $("rv-run").value = String(b); $("rv-other").value = String(a);
  open(b);
});
window.addEventListener("hashchange", () => { if (location.hash === "#review") loadPairs(); });
if (location.hash === "#review") loadPairs();
$("rv-comment-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  if (current === null) return;
  const r = await api("POST", `/api/runs/${current}/comments`, { text: $("rv-comment").value });
  if (r.ok) { $("rv-comment").value = ""; await comments(current); }
});
