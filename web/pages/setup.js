// Setup page: both cameras live (WebSocket JPEG + metadata), peaking toggles, focus metric and history,
// exposure / gain / frame-rate bounded by the camera's limits, histogram, saturation, sync check.
import { api, wsUrl } from "../lib/api.js";
import { el } from "../lib/dom.js";
import { sig } from "../lib/format.js";
import { drawPlot } from "../lib/plot.js";
import { hasControl, isTech, onLease, station } from "../lib/station.js";

// Settings as a technician reads them: exposure to 1 µs, gain to 0.1 dB, frame rate to 0.01 Hz, focus to 0.1 mm
// (a camera may report 1996.246477 mm; nobody sets a lens to a micrometre from here).
const STEP = { exposure_us: 1, gain_db: 0.1, frame_rate_hz: 0.01, focus_mm: 0.1 };
const shown = (key, v) => (typeof v === "number" && STEP[key] ? String(+(Math.round(v / STEP[key]) * STEP[key]).toFixed(2)) : String(v));
const SYNC_TOLERANCE_MS = 1.0;  // one tick of the LED clock: both cameras saw the same millisecond

export const cams = {};  // name -> {img, stats, fps, latency, meta, frames, …} (tests read it as tankside.cameras)

// Histogram (64 bins over the camera's full scale, counts of the preview image) and the focus-metric history
// as uPlot charts (drawPlot, lib/plot.js): the first call builds each chart, later ones update it in place.
const HIST_X = Array.from({ length: 64 }, (_, i) => (100 * (i + 0.5)) / 64);
function drawLive(c, meta) {
  const h = meta.histogram, n = h.length;
  const hx = n === HIST_X.length ? HIST_X : Array.from({ length: n }, (_, i) => (100 * (i + 0.5)) / n);
  drawPlot(c.hist, { series: [{ x: hx, y: h, mode: "bars", color: "#0b5cad", label: "pixels" }], legend: false, ymin: 0,
    xlabel: "grey level (% of full scale)", ylabel: "pixels" });
  const f = meta.focus_history, m = f.length;
  drawPlot(c.focus, { series: [{ x: f.map((_, i) => i - m + 1), y: f, color: "#b00020", label: "focus" }], legend: false,
    xlabel: "frames (newest at 0)", ylabel: "focus metric", hlines: [{ y: meta.focus_best, color: "#2e7d32", label: "best" }] });
}

function panel(c) {
  const b = c.info.bounds;
  const root = el("div", { className: "cam", id: "cam-" + c.name });
  root.append(el("h3", {}, `${c.name} — ${c.info.vendor} ${c.info.model} (${c.info.serial})`));
  const img = el("img", { className: "live", alt: `live view of ${c.name}`, id: `live-${c.name}` });
  const frame = el("div", { className: "live-frame", id: `liveframe-${c.name}` });
  const roiBox = el("div", { className: "roi-box", id: `roibox-${c.name}`, title: "focus ROI: drag to move it" });
  frame.append(img, roiBox);
  root.append(frame);
  const stats = el("p", { className: "stats", id: `stats-${c.name}` }, "waiting for frames…");
  root.append(stats);
  const form = el("form", { className: "cam-settings" });
  for (const [key, label] of [["exposure_us", "Exposure (µs)"], ["gain_db", "Gain (dB)"], ["frame_rate_hz", "Frame rate (Hz)"], ["focus_mm", "Focus (mm)"]]) {
    if (!b[key]) continue;
    const id = `${c.name}-${key}`;
    form.append(el("label", { htmlFor: id }, `${label} [${b[key].minimum}–${b[key].maximum}]`));
    form.append(el("input", { id, name: key, type: "number", min: b[key].minimum, max: b[key].maximum, step: "any", value: shown(key, c.settings[key]) }));
  }
  const apply = el("button", { type: "submit", id: `apply-${c.name}` }, "Apply");
  form.append(apply);
  // one click: the exposure the histogram suggests, applied (and shown in the input) at once
  const suggest = el("button", { type: "button", id: `suggest-${c.name}`, disabled: true }, "Use suggested exposure");
  suggest.addEventListener("click", async () => {
    const us = Math.round(suggest.dataset.us || 0);
    if (!us) return;
    const r = await api("POST", `/api/cameras/${c.name}/settings`, { exposure_us: us });
    msg.textContent = r.ok ? `exposure ${us} µs applied` : (r.data && r.data.detail) || `refused (${r.status})`;
    msg.className = r.ok ? "msg" : "msg alarm-error";
    if (r.ok) showSettings(c.name, r.data.settings);
  });
  form.append(suggest);
  const msg = el("span", { id: `msg-${c.name}`, className: "msg", role: "status" });
  form.append(msg);
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const body = {};
    for (const inp of form.querySelectorAll("input")) if (inp.value !== "" && Number(inp.value) !== cams[c.name].settings[inp.name]) body[inp.name] = Number(inp.value);
    const r = await api("POST", `/api/cameras/${c.name}/settings`, body);
    msg.textContent = r.ok ? "applied" : (r.data && r.data.detail) || `refused (${r.status})`;
    msg.className = r.ok ? "msg" : "msg alarm-error";
    if (r.ok) showSettings(c.name, r.data.settings);
  });
  root.append(form);
  root.append(el("p", { id: `settings-readonly-${c.name}`, className: "note", hidden: true },
    "Exposure, gain and frame rate are set by the technician holding control; this is what the camera reports."));
  const applied = el("p", { id: `readback-${c.name}`, className: "readback" });
  root.append(applied);
  const peak = el("label", {}, " Focus peaking");
  const box = el("input", { type: "checkbox", id: `peaking-${c.name}`, checked: c.peaking });
  // peaking is this browser's own: the stream is reopened asking for it (nobody else's view changes)
  box.addEventListener("change", () => { const k = cams[c.name]; if (k && k.ws) { k.ws.onclose = null; k.ws.close(); } stream(c.name); });
  peak.prepend(box); root.append(peak);
  root.append(focusControls(c));
  const hist = el("div", { className: "plot small", id: `hist-${c.name}`, title: "histogram" });
  const focus = el("div", { className: "plot small", id: `focus-${c.name}`, title: "focus history" });
  hist.dataset.height = focus.dataset.height = "150";
  hist.setAttribute("aria-label", `${c.name} histogram`); focus.setAttribute("aria-label", `${c.name} focus-metric history`);
  root.append(el("div", { className: "plots" }, ""));
  root.lastChild.append(hist, focus);
  cams[c.name] = { img, stats, msg, hist, focus, applied, form, suggest, settings: c.settings, frames: 0, times: [], latency: 0, meta: null,
    roi: c.focus_roi, width: c.settings.roi[2], height: c.settings.roi[3] };
  showSettings(c.name, c.settings);
  return root;
}

// Peaking threshold (DN/px, bounded by the largest possible Sobel magnitude) and the focus-metric ROI
// (px of the camera's image, whole frame when cleared); refusals show the server's message.
function focusControls(c) {
  const form = el("form", { className: "focus-controls", id: `focusform-${c.name}`, noValidate: false });
  const msg = el("span", { id: `focusmsg-${c.name}`, className: "msg", role: "status" });
  const w = c.settings.roi[2], h = c.settings.roi[3];
  const thr = el("input", { id: `${c.name}-threshold`, type: "number", min: 1, max: c.peaking_threshold_max, step: "any", value: c.peaking_threshold });
  form.append(el("label", { htmlFor: thr.id }, `Peaking threshold (DN/px) [>0–${c.peaking_threshold_max}]`), thr);
  const roi = c.focus_roi || [0, 0, w, h];
  const names = [["x", w - 16], ["y", h - 16], ["w", w], ["h", h]];
  const boxes = names.map(([k, max], i) => {
    const inp = el("input", { id: `${c.name}-roi-${k}`, type: "number", min: i < 2 ? 0 : 16, max, step: 1, value: roi[i], className: "roi" });
    form.append(el("label", { htmlFor: inp.id }, ` ROI ${k}`), inp);
    return inp;
  });
  const set = el("button", { type: "submit", id: `focusapply-${c.name}` }, "Set");
  const clear = el("button", { type: "button", id: `roiclear-${c.name}` }, "Whole frame");
  form.append(set, clear, msg);
  const report = (r, ok) => { msg.textContent = r.ok ? ok : (r.data && r.data.detail) || `refused (${r.status})`; msg.className = r.ok ? "msg" : "msg alarm-error"; return r.ok; };
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const t = await api("POST", `/api/cameras/${c.name}/peaking`, { on: c.peaking, threshold: Number(thr.value) });  // threshold only: the default on/off stays
    if (!report(t, "")) return;
    const r = await api("POST", `/api/cameras/${c.name}/focus`, { roi: boxes.map((b) => Number(b.value)) });
    report(r, r.ok ? `threshold ${t.data.threshold} DN/px · focus ROI ${r.data.focus_roi.join(", ")}` : "");
  });
  clear.addEventListener("click", async () => {
    const r = await api("POST", `/api/cameras/${c.name}/focus`, { roi: null });
    report(r, "focus on the whole frame");
  });
  return form;
}

function showSettings(name, s) {
  cams[name].settings = s;
  for (const inp of document.querySelectorAll(`#cam-${name} form.cam-settings input`)) if (s[inp.name] != null && document.activeElement !== inp) inp.value = shown(inp.name, s[inp.name]);
  cams[name].applied.textContent = `Camera reports: exposure ${shown("exposure_us", s.exposure_us)} µs, gain ${shown("gain_db", s.gain_db)} dB, ` +
    `frame rate ${shown("frame_rate_hz", s.frame_rate_hz)} Hz, trigger ${s.trigger_mode}, ${s.pixel_format}, binning ${s.binning}` +
    (s.focus_mm != null ? `, focus ${shown("focus_mm", s.focus_mm)} mm` : "");
}

// Who may change the cameras: the technician holding control. Anyone else sees what the cameras report, not
// inputs and buttons the station would refuse (peaking, threshold and focus ROI stay: they only change a view).
function roles() {
  const can = isTech() && hasControl();
  for (const c of Object.values(cams)) {
    if (!c.form) continue;
    c.form.hidden = !can;
    const ro = document.getElementById(`settings-readonly-${c.form.closest(".cam").id.slice(4)}`);
    if (ro) ro.hidden = can || !station.me;
  }
  for (const id of ["preset-save", "preset-apply"]) { const b = document.getElementById(id); if (b) b.disabled = !can; }
}
onLease(roles);

// The focus ROI drawn on the live image (camera px scaled to the image as shown); dragging it moves the ROI,
// and letting go sets it on the station (the focus metric is measured there from the next frame).
function drawRoi(name) {
  const c = cams[name], box = document.getElementById(`roibox-${name}`);
  const roi = c.roi || [0, 0, c.width, c.height];
  const k = c.img.clientWidth / c.width;
  box.hidden = !c.roi || !c.img.clientWidth;
  if (box.hidden || box.dataset.dragging) return;
  Object.assign(box.style, { left: `${roi[0] * k}px`, top: `${roi[1] * k}px`, width: `${roi[2] * k}px`, height: `${roi[3] * k}px` });
}
function dragRoi(name) {
  const c = cams[name], box = document.getElementById(`roibox-${name}`);
  box.addEventListener("pointerdown", (ev) => {
    if (!c.roi) return;
    ev.preventDefault(); box.setPointerCapture(ev.pointerId);
    const k = c.img.clientWidth / c.width, start = [ev.clientX, ev.clientY], from = c.roi.slice();
    box.dataset.dragging = "1";
    const move = (e) => {
      const x = Math.min(Math.max(0, from[0] + (e.clientX - start[0]) / k), c.width - from[2]);
      const y = Math.min(Math.max(0, from[1] + (e.clientY - start[1]) / k), c.height - from[3]);
      box.dataset.roi = JSON.stringify([Math.round(x), Math.round(y), from[2], from[3]]);
      Object.assign(box.style, { left: `${x * k}px`, top: `${y * k}px` });
    };
    const up = async () => {
      box.removeEventListener("pointermove", move); box.removeEventListener("pointerup", up);
      delete box.dataset.dragging;
      if (!box.dataset.roi) return;
      const roi = JSON.parse(box.dataset.roi); delete box.dataset.roi;
      const r = await api("POST", `/api/cameras/${name}/focus`, { roi });
      const m = document.getElementById(`focusmsg-${name}`);
      m.textContent = r.ok ? `focus ROI ${r.data.focus_roi.join(", ")}` : (r.data && r.data.detail) || `refused (${r.status})`;
      if (r.ok) {
        c.roi = r.data.focus_roi;
        ["x", "y", "w", "h"].forEach((key, i) => { document.getElementById(`${name}-roi-${key}`).value = c.roi[i]; });
      }
      drawRoi(name);
    };
    box.addEventListener("pointermove", move); box.addEventListener("pointerup", up);
  });
}

function stream(name) {
  const c = cams[name];
  const box = document.getElementById(`peaking-${name}`);
  const ws = new WebSocket(wsUrl(`/api/cameras/${name}/live?peaking=${box && !box.checked ? 0 : 1}`));
  c.ws = ws;
  ws.binaryType = "blob";
  let pending = null;
  ws.onmessage = (m) => {
    if (typeof m.data === "string") { pending = JSON.parse(m.data); return; }
    const meta = pending; pending = null; if (!meta) return;
    const now = Date.now();
    const url = URL.createObjectURL(m.data);
    c.img.onload = () => URL.revokeObjectURL(url);
    c.img.src = url;
    c.frames += 1; c.meta = meta;
    c.times.push(now); while (c.times.length && now - c.times[0] > 2000) c.times.shift();
    c.latency = now - meta.t_capture_unix * 1000;
    const fps = c.times.length > 1 ? (c.times.length - 1) / ((now - c.times[0]) / 1000) : 0;
    c.fps = fps;
    const st = meta.statistics;
    c.roi = meta.focus_roi; drawRoi(name);
    if (c.suggest) {
      const us = Math.round(meta.suggested_exposure_us);
      c.suggest.dataset.us = String(us);
      c.suggest.textContent = `Use suggested exposure (${us} µs)`;
      c.suggest.disabled = Math.abs(us - meta.settings.exposure_us) < 1;
    }
    c.stats.textContent = `${fps.toFixed(1)} fps · latency ${c.latency.toFixed(0)} ms · focus ${meta.focus.toFixed(1)} (best ${meta.focus_best.toFixed(1)}) · ` +
      `mean ${meta.mean_dn.toFixed(1)} DN · saturated ${(100 * meta.saturated).toFixed(2)} % · suggested exposure ${meta.suggested_exposure_us.toFixed(0)} µs · ` +
      `frames ${st.delivered}, dropped ${st.dropped}, incomplete ${st.incomplete}` + (meta.warning ? ` · ⚠ ${meta.warning}` : "");
    if (c.frames % 2 === 0) drawLive(c, meta);
    if (meta.settings.exposure_us !== c.settings.exposure_us || meta.settings.gain_db !== c.settings.gain_db) showSettings(name, meta.settings);
  };
  ws.onclose = () => {  // the figures shown are no longer current: say so until frames come again
    if (c.ws !== ws) return;  // replaced (peaking toggled): the new socket carries on
    c.stats.textContent = "no preview from the station — reconnecting…";
    c.times = [];
    setTimeout(() => stream(name), 1000);
  };
}

async function setupCameras() {
  const host = document.getElementById("camera-setup");
  const r = await api("GET", "/api/cameras");
  if (!r.ok) { host.textContent = `cameras unavailable (${r.status})`; return; }
  const row = el("div", { className: "cams" });
  r.data.cameras.forEach((c) => row.append(panel(c)));
  host.replaceChildren(row);
  const sync = el("button", { id: "sync-button" }, "Sync check (LED clock)");
  const out = el("span", { id: "sync-result", role: "status" });
  sync.addEventListener("click", async () => {
    const s = await api("GET", "/api/cameras/sync");
    if (!s.ok) { out.textContent = ` sync check failed: ${(s.data && s.data.detail) || s.status}`; out.className = "alarm-error"; return; }
    const tol = s.data.tolerance_ms != null ? s.data.tolerance_ms : SYNC_TOLERANCE_MS;
    const pass = s.data.passed != null ? s.data.passed : Math.abs(s.data.offset_ms) <= tol && s.data.same_trigger !== false;
    out.className = pass ? "ok" : "alarm-error";
    out.textContent = ` ${pass ? "PASS" : "FAIL"}: offset ${sig(s.data.offset_ms, 3)} ms (limit ±${sig(tol, 3)} ms; triggers ` +
      `${s.data.trigger_counts.join(" / ")})${s.data.note ? " — " + s.data.note : ""}`;
  });
  host.append(sync, out);
  host.append(presetControls());
  r.data.cameras.forEach((c) => { stream(c.name); dragRoi(c.name); });
  roles();
}

// Session presets: save what the cameras report into a session of the archive, apply it back.
function presetControls() {
  const box = el("div", { className: "presets", id: "preset-controls" });
  const list = el("datalist", { id: "preset-sessions" });
  const label = el("label", { htmlFor: "preset-session" }, " Session ");
  const input = el("input", { id: "preset-session", type: "text", maxLength: 128, placeholder: "session name" });
  input.setAttribute("list", "preset-sessions");
  const save = el("button", { id: "preset-save", type: "button" }, "Save as session preset");
  const apply = el("button", { id: "preset-apply", type: "button" }, "Apply preset");
  const out = el("p", { id: "preset-result", role: "status" });
  const describe = (settings) => Object.entries(settings).map(([n, s]) =>
    `${n}: exposure ${s.exposure_us} µs, gain ${s.gain_db} dB, ${s.frame_rate_hz} Hz, ${s.pixel_format}` +
    (s.focus_mm == null ? "" : `, focus ${s.focus_mm} mm`)).join(" · ");
  save.addEventListener("click", async () => {
    const r = await api("POST", "/api/cameras/presets/save", { session: input.value });
    out.className = r.ok ? "" : "alarm-error";
    out.textContent = r.ok ? `saved to ${r.data.session}: ${describe(r.data.presets.cameras)}` : (r.data && r.data.detail) || `refused (${r.status})`;
  });
  apply.addEventListener("click", async () => {
    const r = await api("POST", "/api/cameras/presets/apply", { session: input.value });
    out.className = r.ok ? "" : "alarm-error";
    out.textContent = r.ok ? `cameras accepted: ${describe(r.data.settings)}` : (r.data && r.data.detail) || `refused (${r.status})`;
    if (r.ok) for (const [n, s] of Object.entries(r.data.settings)) if (cams[n]) showSettings(n, s);
  });
  api("GET", "/api/sessions").then((r) => {
    if (!r.ok) return;
    list.replaceChildren(...r.data.sessions.map((s) => el("option", { value: s.name })));
    if (!input.value && r.data.sessions.length) input.value = r.data.sessions[r.data.sessions.length - 1].name;
  });
  box.append(el("h3", {}, "Session preset"), label, input, list, save, apply, out);
  return box;
}
setupCameras();
