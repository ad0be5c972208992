// Review page, "Motion capture" panel: the first frame pair of a run with the detected marker candidates drawn over
// it (SVG), first-pair matching by clicks (left, then right) or automatically (epipolar), a background tracking job
// (POST /api/runs/{id}/tracks, polled), then the marker heights and body angles (or distance) against time, a free
// decay analysis (ζ, f_n, f_d, critical damping, with the extrema used), absorbed power (model and full scale), and a
// comparison with a reference system's export (QTM TSV or CSV, eq. 4.5–4.7, both traces and their difference).
// Pixels from the API: origin top-left, pixel centres at integers — pixel (u, v) is drawn centred at (u + ½, v + ½)
// of an SVG whose viewBox is the image size.  Refusals are shown in the server's own words (its `detail`).
import { api, refusal as detail } from "../lib/api.js";
import { $, fillSummary as summary } from "../lib/dom.js";
import { sigOrDash as fmt } from "../lib/format.js";
import { drawPlot } from "../lib/plot.js";

const SVGNS = "http://www.w3.org/2000/svg";
const COLOURS = ["#c62828", "#1565c0", "#2e7d32", "#6a1b9a", "#ef6c00", "#00838f", "#ad1457", "#5d4037"];
const SNAP_PX = 30;  // a click takes the nearest candidate within this many image pixels
const st = { run: null, cand: null, pairs: [], pending: null, auto: false, poll: null };

function svgEl(name, attrs, text) {
  const e = document.createElementNS(SVGNS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}
function draw() {
  if (!st.cand) return;
  for (const c of [0, 1]) {
    const svg = $(`mc-svg-${c}`), [w, h] = st.cand.image_size[c];
    svg.setAttribute("viewBox", `0 0 ${w} ${h}`);
    svg.replaceChildren();
    const r = Math.max(3, w / 80);
    st.cand.cameras[c].forEach(([u, v], i) => {
      const k = st.pairs.findIndex((p) => p[c] === i);
      const pend = c === 0 && st.pending === i;
      const colour = k >= 0 ? COLOURS[k % COLOURS.length] : pend ? "#ff9800" : "#ffeb3b";
      const g = svgEl("g", { class: "mc-cand", "data-camera": c, "data-index": i });
      g.append(svgEl("circle", { cx: u + 0.5, cy: v + 0.5, r: k >= 0 || pend ? r * 1.5 : r, fill: "none", stroke: colour,
        "stroke-width": Math.max(1, w / 320) * (k >= 0 || pend ? 2 : 1) }));
      if (k >= 0) g.append(svgEl("text", { x: u + 0.5 + r * 1.8, y: v + 0.5 - r * 1.2, fill: colour, "font-size": r * 3.2, "font-weight": "bold" }, `M${k}`));
      svg.append(g);
    });
  }
  const ol = $("mc-pairs");
  ol.replaceChildren();
  st.pairs.forEach(([a, b], k) => {
    const [ul, vl] = st.cand.cameras[0][a], [ur, vr] = st.cand.cameras[1][b];
    const li = document.createElement("li");
    li.style.color = COLOURS[k % COLOURS.length];
    li.textContent = `M${k}: left (${ul.toFixed(1)}, ${vl.toFixed(1)}) px ↔ right (${ur.toFixed(1)}, ${vr.toFixed(1)}) px`;
    ol.append(li);
  });
  const n = st.cand.cameras[0].length;
  $("mc-help").textContent = st.pending !== null ? "Now click the same marker in the right image."
    : st.auto ? `Automatic epipolar match: ${st.pairs.length} pair(s). Track, or clear and click the pairs yourself.`
      : `${st.pairs.length} of ${n} marker(s) paired. Click a marker in the left image, then its partner in the right image — or press Automatic.`;
  $("mc-track").disabled = st.pairs.length === 0;
}
// Image pixel of a click on camera c's view (the SVG is laid over the image at the same size).
function toPixel(c, ev) {
  const rect = $(`mc-svg-${c}`).getBoundingClientRect(), [w, h] = st.cand.image_size[c];
  return [(ev.clientX - rect.left) * (w / rect.width) - 0.5, (ev.clientY - rect.top) * (h / rect.height) - 0.5];
}
function nearest(c, [u, v]) {
  let best = -1, dist = Infinity;
  st.cand.cameras[c].forEach(([a, b], i) => { const d = Math.hypot(a - u, b - v); if (d < dist) { dist = d; best = i; } });
  return dist <= SNAP_PX ? best : -1;
}
function click(c, ev) {
  if (!st.cand) return;
  const i = nearest(c, toPixel(c, ev));
  if (i < 0) { $("mc-help").textContent = `No marker within ${SNAP_PX} px of that click in the ${c ? "right" : "left"} image.`; return; }
  if (st.auto) { st.pairs = []; st.auto = false; }
  if (c === 0) {
    st.pairs = st.pairs.filter((p) => p[0] !== i);
    st.pending = i;
  } else if (st.pending === null) {
    $("mc-help").textContent = "Click the marker in the left image first.";
    return;
  } else {
    st.pairs = st.pairs.filter((p) => p[1] !== i);
    st.pairs.push([st.pending, i]);
    st.pending = null;
  }
  draw();
}

async function open(id) {
  st.run = id; st.cand = null; st.pairs = []; st.pending = null; st.auto = false;
  if (st.poll) { clearTimeout(st.poll); st.poll = null; }
  $("mc-body").hidden = true; $("mc-results").hidden = true;
  $("mc-track-status").textContent = ""; $("mc-progress").value = 0;
  $("mc-decay-result").replaceChildren(); $("mc-power-result").replaceChildren(); $("mc-rao-result").replaceChildren();
  $("mc-compare-result").replaceChildren(); $("mc-compare-status").textContent = "";
  $("mc-status").textContent = "Looking for markers in the first frame pair…";
  const r = await api("GET", `/api/runs/${id}/markers/first`);
  if (st.run !== id) return;
  if (!r.ok) { $("mc-status").textContent = `No motion capture for this run: ${detail(r)}`; return; }
  st.cand = r.data;
  const n = st.cand.cameras.map((c) => c.length);
  if (n[0] === 0 || n[1] === 0) {
    $("mc-status").textContent = `No markers in the first frame pair (${n[0]} left, ${n[1]} right): nothing to track.`;
    return;
  }
  const b = st.cand.body;
  $("mc-status").textContent = (b ? `Simulated float (${b.motion}; true ζ ${b.damping_ratio}, f_n ${b.natural_hz} Hz). `
    : "This run was recorded without a floating body: the spots may be the projected dots, not markers. ")
    + `Frame ${st.cand.frame}: ${n[0]} candidate(s) left, ${n[1]} right` + (st.cand.match ? "; an automatic match exists." : `; no automatic match (${st.cand.match_error}).`);
  $("mc-auto").disabled = !st.cand.match;
  for (const c of [0, 1]) $(`mc-img-${c}`).src = `/api/runs/${id}/frames/${st.cand.frame}/${c}.png`;
  $("mc-body").hidden = false;
  draw();
  const s = await api("GET", `/api/runs/${id}/tracks/status`);
  if (s.ok && s.data.state === "done") await results(id);
  else if (s.ok && s.data.state === "running") poll(id);
}

async function track() {
  const id = st.run;
  const body = { max_residual_px: Number($("mc-resid").value), markers: st.pairs.length };
  if (!st.auto) body.first_match = st.pairs.map(([a, b]) => [...st.cand.cameras[0][a], ...st.cand.cameras[1][b]]);
  const r = await api("POST", `/api/runs/${id}/tracks`, body);
  if (!r.ok) { $("mc-track-status").textContent = `Tracking refused (${r.status}): ${detail(r)}`; return; }
  $("mc-track-status").textContent = "Tracking…";
  poll(id);
}
function poll(id) {
  st.poll = setTimeout(async () => {
    st.poll = null;
    if (st.run !== id) return;
    const r = await api("GET", `/api/runs/${id}/tracks/status`);
    if (!r.ok) { $("mc-track-status").textContent = `Status unavailable: ${detail(r)}`; return; }
    const s = r.data;
    if (s.total) { $("mc-progress").max = s.total; $("mc-progress").value = s.done; }
    if (s.state === "running") { $("mc-track-status").textContent = `Tracking… ${s.done} of ${s.total || "?"} frame pairs`; poll(id); return; }
    if (s.state === "failed") { $("mc-track-status").textContent = `Tracking failed: ${s.error}`; return; }
    $("mc-track-status").textContent = s.seconds !== undefined
      ? `Tracked ${s.total} frame pairs in ${s.seconds.toFixed(1)} s: ${s.markers} markers, ${s.measured_percent.toFixed(1)} % measured.` : "Tracks on file.";
    await results(id);
  }, 300);
}

async function results(id) {
  const r = await api("GET", `/api/runs/${id}/tracks?max_points=1500`);
  if (st.run !== id) return;
  if (!r.ok) { $("mc-track-status").textContent = `Tracks unavailable: ${detail(r)}`; return; }
  const d = r.data;
  $("mc-results").hidden = false;
  $("mc-summary").textContent = `${d.frames} frames, markers ${d.markers.map((m) => `${m.name} ${m.measured_percent} %`).join(", ")} measured; ` +
    `median reprojection residual ${fmt(d.median_residual_px, 3)} px` +
    (d.angles_deg ? "; body angles are relative to the first frame with every marker measured." : ".");
  drawPlot($("mc-plot-z"), { xlabel: "time (s)", ylabel: "z (mm)",
    series: d.markers.map((m, k) => ({ x: d.t_s, y: m.z, color: COLOURS[k % COLOURS.length], label: `${m.name} z (mm)` })) });
  if (d.angles_deg) {
    drawPlot($("mc-plot-body"), { xlabel: "time (s)", ylabel: "angle (deg)", series: [
      { x: d.t_s, y: d.angles_deg.pitch, color: "#1565c0", label: "pitch (deg)" },
      { x: d.t_s, y: d.angles_deg.roll, color: "#c62828", label: "roll (deg)" },
      { x: d.t_s, y: d.angles_deg.yaw, color: "#2e7d32", label: "yaw (deg)" }] });
  } else if (d.distance_mm) {
    drawPlot($("mc-plot-body"), { xlabel: "time (s)", ylabel: "distance (mm)", series: [{ x: d.t_s, y: d.distance_mm, color: "#6a1b9a", label: "distance M0–M1 (mm)" }] });
  } else {
    $("mc-plot-body").textContent = "One marker: no body angle or distance.";
  }
  const q = d.angles_deg ? "pitch" : d.distance_mm ? "distance" : "z";
  $("mc-decay-q").value = q; $("mc-power-q").value = q === "pitch" ? "pitch" : q;
  $("mc-cmp-q").value = q;
  if (!$("mc-start").value && st.cand && st.cand.body && st.cand.body.release_s !== undefined) $("mc-start").value = st.cand.body.release_s;
}

const param = (q, name, el) => { if ($(el).value !== "") q.set(name, $(el).value); };
async function decay() {
  const q = new URLSearchParams({ quantity: $("mc-decay-q").value, max_points: "1500" });
  param(q, "inertia", "mc-inertia"); param(q, "stiffness", "mc-stiffness"); param(q, "start", "mc-start");
  const r = await api("GET", `/api/runs/${st.run}/tracks/decay?${q}`);
  if (!r.ok) { summary($("mc-decay-result"), [["refused", detail(r)]]); return; }
  const d = r.data, u = d.unit;
  drawPlot($("mc-plot-decay"), { xlabel: "time (s)", ylabel: `${d.quantity} (${u})`, series: [
    { x: d.t_s, y: d.values, color: "#1565c0", label: `${d.name} (${u})` },
    { x: d.peak_t_s, y: d.peak_values, color: "#c62828", label: "extrema used", mode: "points", hollow: true }] });
  const rows = [["ζ (damping ratio)", fmt(d.damping_ratio)], ["f_n (natural)", `${fmt(d.natural_frequency_hz)} Hz`],
    ["f_d (damped)", `${fmt(d.damped_frequency_hz)} Hz`], ["log decrement δ", fmt(d.log_decrement)], ["extrema used", String(d.peaks_used)]];
  if (d.critical_damping !== undefined) rows.push(["critical damping 2√(Ik)", `${fmt(d.critical_damping)} N·m·s/rad`], ["damping ζ·c_c", `${fmt(d.damping)} N·m·s/rad`]);
  summary($("mc-decay-result"), rows);
}
async function power() {
  const q = new URLSearchParams({ quantity: $("mc-power-q").value, max_points: "1500" });
  param(q, "damping", "mc-damping"); param(q, "stiffness", "mc-pstiff"); param(q, "scale", "mc-scale"); param(q, "window", "mc-window");
  const r = await api("GET", `/api/runs/${st.run}/tracks/power?${q}`);
  if (!r.ok) { summary($("mc-power-result"), [["refused", detail(r)]]); return; }
  const d = r.data;
  drawPlot($("mc-plot-power"), { xlabel: "time (s)", ylabel: "P (W)", ymin: 0, series: [{ x: d.t_s, y: d.power_w, color: "#ef6c00", label: `P(t) from ${d.name} (W)` }],
    vlines: [{ x: d.window_s[0], color: "#555", label: "window" }, { x: d.window_s[1], color: "#555" }] });
  summary($("mc-power-result"), [["window", `${fmt(d.window_s[0])}–${fmt(d.window_s[1])} s`], ["mean power, model", `${fmt(d.mean_power_w)} W`],
    [`mean power, full scale (1:${fmt(d.scale)})`, `${fmt(d.mean_power_full_w)} W`],
    ["peak power, model / full scale", `${fmt(d.max_power_w)} W / ${fmt(d.max_power_full_w)} W`], ["damping, full scale", `${fmt(d.damping_full)} ${d.damping_unit}`]]);
}

// Regular-wave response: the run's motion and its front probe, both amplitudes by harmonic fit (eq. 4.10).
async function rao() {
  const q = new URLSearchParams({ quantity: $("mc-rao-q").value, max_points: "1500" });
  param(q, "probe", "mc-rao-probe"); param(q, "freq_hz", "mc-rao-freq"); param(q, "window", "mc-rao-window");
  param(q, "scale", "mc-rao-scale");
  const r = await api("GET", `/api/runs/${st.run}/tracks/rao?${q}`);
  if (!r.ok) { summary($("mc-rao-result"), [["refused", detail(r)]]); return; }
  const d = r.data, fs = d.full_scale;
  drawPlot($("mc-plot-rao"), { xlabel: "time (s)", ylabel: `${d.motion_unit} | mm`, series: [
    { x: d.motion.t_s, y: d.motion.values, color: "#1565c0", label: `${d.motion.name} (${d.motion_unit})` },
    { x: d.probe.t_s, y: d.probe.eta_mm, color: "#2e7d32", label: `η ${d.probe.name} (mm)` }] });
  summary($("mc-rao-result"), [["frequency", `${fmt(d.freq_hz)} Hz (from the ${d.frequency_from})`],
    ["motion amplitude", `${fmt(d.motion_amplitude)} ${d.motion_unit}`], ["wave amplitude", `${fmt(d.wave_amplitude_mm)} mm`],
    ["RAO, model", `${fmt(d.rao)} ${d.rao_unit}`],
    [`RAO, full scale (1:${fmt(fs.scale)})`, `${fmt(fs.rao)} ${fs.rao_unit} at a ${fmt(fs.period_s)} s period`]]);
}

// "Compare with a reference": the chosen file is read here (file.text()) and sent with the options; the server
// compares it with the run's tracks (eq. 4.5–4.7) and keeps nothing.  Plots: both traces, and S − Q.
const MAX_REF_BYTES = 20 * 1024 * 1024;
async function compare() {
  const id = st.run, file = $("mc-ref-file").files[0], out = $("mc-compare-result");
  if (!file) { $("mc-compare-status").textContent = "Choose a reference file first (.tsv QTM export or .csv trace)."; return; }
  if (file.size > MAX_REF_BYTES) {
    $("mc-compare-status").textContent = `Refused: ${file.name} is ${(file.size / 2 ** 20).toFixed(1)} MiB; the limit is 20 MiB.`;
    return;
  }
  $("mc-compare-status").textContent = `Comparing with ${file.name}…`;
  const body = { name: file.name, content: await file.text(), quantity: $("mc-cmp-q").value,
    pair: [Number($("mc-cmp-a").value), Number($("mc-cmp-b").value)], remove_offset: $("mc-cmp-offset").checked,
    align_space: $("mc-cmp-align").checked, min_reference: Number($("mc-cmp-min").value || 0), zero: $("mc-cmp-zero").value,
    max_points: 1500 };
  if ($("mc-cmp-lag").value !== "") body.lag_s = Number($("mc-cmp-lag").value);
  const r = await api("POST", `/api/runs/${id}/tracks/compare`, body);
  if (st.run !== id) return;
  if (!r.ok) { $("mc-compare-status").textContent = `Comparison refused (${r.status}): ${detail(r)}`; return; }
  const d = r.data, u = d.unit;
  $("mc-compare-status").textContent = `${d.measured_name} (S) against ${d.reference_name} (Q) from ${d.reference_file}.`;
  drawPlot($("mc-plot-cmp"), { xlabel: "time (s)", ylabel: `${d.quantity} (${u})`, series: [
    { x: d.t_s, y: d.reference, color: "#c62828", label: `reference Q: ${d.reference_name} (${u})` },
    { x: d.t_s, y: d.measured, color: "#1565c0", label: `stereo S: ${d.measured_name} (${u})`, dash: [6, 4] }] });
  drawPlot($("mc-plot-diff"), { xlabel: "time (s)", ylabel: `S − Q (${u})`, series: [
    { x: d.t_s, y: d.difference, color: "#6a1b9a", label: `difference S − Q (${u})` }], hlines: [{ y: 0, color: "#555" }] });
  const rows = [["mean % difference (eq. 4.6)", `${fmt(d.mean_percent_difference)} %`], ["SD of % difference", `${fmt(d.sd_percent_difference)} %`],
    ["RMSE (eq. 4.7)", `${fmt(d.rmse)} ${u}`], ["lag (S behind Q)", `${fmt(d.lag_s)} s`],
    ["offset removed", d.remove_offset ? `${fmt(d.offset)} ${u}` : "none"],
    ["samples (in %)", `${d.n_samples} (${d.n_percent_samples} with |Q| > ${fmt(d.min_reference)} ${u})`]];
  if (d.space_rms_mm !== undefined) rows.push(["space fit RMS", `${fmt(d.space_rms_mm)} mm`],
    ["translation", `${d.translation_mm.map((v) => fmt(v)).join(", ")} mm`]);
  summary(out, rows);
}

for (const c of [0, 1]) $(`mc-svg-${c}`).addEventListener("click", (ev) => click(c, ev));
$("mc-clear").addEventListener("click", () => { st.pairs = []; st.pending = null; st.auto = false; draw(); });
$("mc-auto").addEventListener("click", () => {
  if (!st.cand || !st.cand.match) return;
  st.pairs = st.cand.match.map((p) => [p[0], p[1]]); st.pending = null; st.auto = true; draw();
});
$("mc-track").addEventListener("click", track);
$("mc-decay").addEventListener("submit", (e) => { e.preventDefault(); decay(); });
$("mc-power").addEventListener("submit", (e) => { e.preventDefault(); power(); });
$("mc-compare").addEventListener("submit", (e) => { e.preventDefault(); compare(); });
$("mc-rao").addEventListener("submit", (e) => { e.preventDefault(); rao(); });
export const openMotion = open;
