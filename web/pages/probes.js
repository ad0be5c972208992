// Probes page: the auto-calibration wizard (start, live reading-vs-rail-position plot as the points come
// in over the station's "probe_cal" events, the fit and its residuals, accept or redo) and each probe's
// calibration history.  The routine calibrates the chosen board channel (probe input c, stored as probe{c}: the
// calibration a recording converts that channel with); the board's channels and each one's calibration state come
// from GET /api/probes/channels.  Only the technician holding control starts, accepts or redoes.
import { api, formatDetail } from "../lib/api.js";
import { $, cell, fillSummary } from "../lib/dom.js";
import { sig, when } from "../lib/format.js";
import { drawPlot } from "../lib/plot.js";
import { hasControl, isTech, on, onLease, onLink, station } from "../lib/station.js";

const FIELDS = ["step_mm", "n_up", "n_down", "n_up2", "move_s", "dwell_s", "sample_hz", "settle"];
const INT = new Set(["n_up", "n_down", "n_up2", "sample_hz"]);
const PASS_COLOR = { start: "#1b1f24", up: "#0b5cad", down: "#a15c00" };
const pr = { cal: { state: "idle", points: [] } };
const canEdit = () => isTech();
const canRun = () => canEdit() && hasControl();
const fmt = (v, d = 6) => sig(v, d);

function body() {
  const b = { channel: parseInt($("pr-channel").value, 10) };
  for (const k of FIELDS) {
    const v = $("pr-" + k).value.trim();
    if (v !== "") b[k] = INT.has(k) ? parseInt(v, 10) : Number(v);
  }
  return b;
}

function plot(c) {
  const pts = c.points || [];
  const series = [];
  for (const pass of ["start", "up", "down"]) {
    const sel = pts.filter((p) => p.pass === pass);
    if (sel.length) series.push({ x: sel.map((p) => p.position_mm), y: sel.map((p) => p.reading), mode: "points",
      color: PASS_COLOR[pass], hollow: pass === "down", label: pass === "start" ? "start" : pass + " pass" });
  }
  const f = c.fit;
  if (f) {
    const xs = pts.map((p) => p.position_mm);
    const lo = Math.min(...xs), hi = Math.max(...xs);
    series.push({ x: [lo, hi], y: [f.offset - f.gain * lo, f.offset - f.gain * hi], color: "#1d7a35", width: 1.5,
      label: `fit: reading = ${fmt(f.offset)} + ${fmt(f.gain)} · level (level = −position)` });
  }
  drawPlot($("pr-plot"), { series, xlabel: "rail position (mm, up +)", ylabel: "probe reading (ADC counts)" });
  if (f) {
    drawPlot($("pr-resid"), { series: [{ x: f.level_mm, y: f.residual_mm, mode: "points", color: "#b00020", label: "residual (mm)" }],
      xlabel: "water level on the probe (mm)", ylabel: "residual (mm)", hlines: [{ y: 0, color: "#8a939e" }] });
  } else drawPlot($("pr-resid"), { series: [], xlabel: "water level on the probe (mm)", ylabel: "residual (mm)" });
}

function renderFit(f) {
  const rows = f ? [["Probe", f.probe], ["Gain", `${fmt(f.gain)} counts per mm`], ["Offset", `${fmt(f.offset)} counts`],
    ["R²", fmt(f.r2, 8)], ["Residual RMS", `${fmt(f.residual_rms_mm, 4)} mm`], ["Hysteresis (up vs down)", `${fmt(f.hysteresis_mm, 4)} mm`],
    ["Points", String(f.points)]] : [];
  fillSummary($("pr-fit"), rows);
}

// Where the rail is and about how long the routine still takes: its planned duration (board seconds, over
// the board's time scale) times the share of points still to come — no clock shared with the station needed.
function eta(c) {
  const pts = c.points || [], n = pts.length;
  if (!c.expected || c.duration_s == null) return "";
  const left = (c.duration_s / (c.time_scale || 1)) * (1 - n / c.expected);
  const rail = n ? `; rail at ${fmt(pts[n - 1].position_mm, 4)} mm` : "";
  return `${rail}; about ${Math.max(0, left).toFixed(0)} s left`;
}

function render(c) {
  if (c.rev !== undefined && pr.cal && pr.cal.rev !== undefined && c.rev < pr.cal.rev) return;  // older snapshot
  pr.cal = c;
  const n = (c.points || []).length;
  $("pr-progress").max = c.expected || 53;
  $("pr-progress").value = n;
  const which = c.channel != null ? `${c.probe}, board channel ${c.channel}` : c.probe;
  const st = c.state === "running" ? `running: ${n} / ${c.expected} points (${which})${eta(c)}` : c.state === "fitted" ? `fitted: ${n} points — accept or redo` : c.state;
  $("pr-state").textContent = st;
  const m = $("pr-message");
  m.textContent = c.state === "running" ? "" : c.message || "";
  m.className = c.state === "failed" || c.state === "stopped" ? "bad" : c.state === "accepted" ? "ok" : "";
  plot(c);
  renderFit(c.fit);
  if (c.state === "accepted") { loadProbes(c.probe); loadChannels(); }
  else if (c.state === "fitted" || c.state === "failed") loadChannels();  // the board's inputs are counted by now
  buttons();
}

function buttons() {
  const s = station.linkUp ? pr.cal.state : "unknown";
  $("pr-start").disabled = !(canRun() && s !== "running" && s !== "unknown");
  $("pr-stop").disabled = !(canRun() && s === "running");
  $("pr-home").disabled = !(canRun() && s !== "running" && s !== "homing" && s !== "unknown");
  $("pr-accept").disabled = !(canRun() && s === "fitted");
  $("pr-redo").disabled = !(canRun() && ["fitted", "failed", "stopped"].includes(s));
  $("pr-readonly").hidden = canEdit() || !station.me;
  document.querySelectorAll("#pr-form input, #pr-form select").forEach((el) => { el.disabled = !canEdit(); });
}

function channelNote() {
  const c = $("pr-channel").value;
  $("pr-channel-note").textContent = `stored as probe${c}`;
  $("pr-channel-note").title = `probe${c} is the calibration recordings convert channel ${c}'s counts with`;
}

// The board's probe inputs and each one's calibration state; the channel choice keeps its value where it can.
async function loadChannels() {
  const r = await api("GET", "/api/probes/channels");
  if (!r.ok) return;
  const sel = $("pr-channel"), keep = sel.value;
  sel.replaceChildren();
  const tb = $("pr-channels").querySelector("tbody");
  tb.replaceChildren();
  for (const ch of r.data.inputs) {
    const o = document.createElement("option");
    o.value = String(ch.channel);
    o.textContent = String(ch.channel);
    sel.appendChild(o);
    const tr = document.createElement("tr");
    tr.dataset.channel = String(ch.channel);
    const cal = ch.calibration;
    const what = !cal ? "none (counts)" : cal.probe === ch.probe ? cal.probe : `${cal.probe} (no ${ch.probe})`;
    [String(ch.channel), what, cal ? fmt(cal.gain) : "", cal ? when(cal.created_unix) : ""].forEach((t) => cell(tr, t));
    tr.title = !cal ? `no calibration: a recording stores channel ${ch.channel}'s raw counts`
      : `${cal.file}, R² ${fmt(cal.r2, 8)}${cal.probe === ch.probe ? "" : ` (the newest calibration, used for channel 0 until ${ch.probe} exists)`}`;
    tr.className = cal ? "ok" : "";
    if (cal) tr.addEventListener("click", () => loadHistory(cal.probe));
    tb.appendChild(tr);
  }
  if ([...sel.options].some((o) => o.value === keep)) sel.value = keep;
  $("pr-channels-note").textContent = r.data.channels == null ? r.data.why : `${r.data.channels} probe input(s) on this board`;
  channelNote();
}


async function loadProbes(show) {
  const r = await api("GET", "/api/probes");
  if (!r.ok) return;
  const tb = $("pr-probes").querySelector("tbody");
  tb.replaceChildren();
  for (const p of r.data.probes) {
    const tr = document.createElement("tr");
    [p.probe, fmt(p.gain), fmt(p.r2, 8), when(p.created_unix), String(p.calibrations)].forEach((t) => cell(tr, t));
    tr.addEventListener("click", () => loadHistory(p.probe));
    tb.appendChild(tr);
  }
  if (show) loadHistory(show);
}

async function loadHistory(probe) {
  const r = await api("GET", `/api/probes/${encodeURIComponent(probe)}/history`);
  const tb = $("pr-history").querySelector("tbody");
  tb.replaceChildren();
  $("pr-history-title").textContent = r.ok ? `History of ${probe} (newest first)` : formatDetail(r.data ? r.data.detail : r.status);
  if (!r.ok) return;
  for (const h of r.data.history) {
    const tr = document.createElement("tr");
    [when(h.created_unix), fmt(h.gain), fmt(h.offset), fmt(h.r2, 8), fmt(h.hysteresis_mm, 3), h.accepted_by || ""].forEach((t) => cell(tr, t));
    tb.appendChild(tr);
  }
}

async function act(path, b) {
  const r = await api("POST", path, b);
  if (!r.ok) {
    const m = $("pr-message");
    m.textContent = `${path.split("/").pop()} refused: ${formatDetail(r.data ? r.data.detail : r.status)}`;
    m.className = "bad";
  } else if (r.data && r.data.state) render(r.data);
}

$("pr-start").addEventListener("click", () => act("/api/probes/calibrate", body()));
$("pr-home").addEventListener("click", () => act("/api/probes/home"));
$("pr-stop").addEventListener("click", () => act("/api/probes/calibration/stop"));
$("pr-accept").addEventListener("click", () => act("/api/probes/calibration/accept"));
$("pr-redo").addEventListener("click", () => act("/api/probes/calibration/redo"));
$("pr-form").addEventListener("submit", (e) => e.preventDefault());
$("pr-channel").addEventListener("change", channelNote);
// The routine's state as the station publishes it (the same shape as GET /api/probes/calibration).
on("probe_cal", ["state", "rev", "points", "expected", "probe", "channel", "fit", "message", "duration_s", "time_scale"], render);
on("hello", [], async () => {  // the station's state as it is now, whatever revision the page had seen
  const r = await api("GET", "/api/probes/calibration");
  if (r.ok) { pr.cal = { state: "unknown", points: [] }; render(r.data); }
  loadProbes();
  loadChannels();
});
onLease(buttons);
onLink((up) => { if (!up) { $("pr-state").textContent = "unknown (link lost)"; buttons(); } });
// the canvases have their size only once the page is shown
window.addEventListener("hashchange", () => { if (location.hash === "#probes") { plot(pr.cal); buttons(); } });
