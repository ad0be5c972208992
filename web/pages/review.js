// Review page: run metadata, elevation and probe time series (uPlot), maps (server-drawn matplotlib PNGs),
// comments, downloads, comparison.
import { api } from "../lib/api.js";
import { $ } from "../lib/dom.js";
import { drawPlot } from "../lib/plot.js";
import { openMotion } from "./motion.js";

let current = null;
const MAPS = { amplitude: "rv-amp", phase: "rv-phase", xtz: "rv-xtz", rao: "rv-rao" };
// Elevation at the centre node and the probes against time, one uPlot chart (drawPlot, lib/plot.js).
function plot(s) {
  const colours = ["#c62828", "#2e7d32", "#6a1b9a", "#ef6c00"];
  const series = [{ x: s.t, y: s.eta_centre, color: "#1565c0", label: "η centre node (mm)" },
    ...Object.entries(s.probes).map(([name, v], k) => ({ x: s.probe_t, y: v, color: colours[k % 4], label: `${name} (mm)` }))];
  drawPlot($("rv-plot"), { series, xlabel: "time (s)", ylabel: "η (mm)" });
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
  $("rv-meta").textContent = "";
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
  $("rv-meta").textContent = JSON.stringify(r.data, null, 1);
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
  openMotion(id);  // the motion-capture panel (pages/motion.js)
  await comments(id);
}
export const openRun = open;
$("rv-show3d").addEventListener("click", async () => {
  if (current === null) return;
  const r = await api("POST", `/api/runs/${current}/view?frame=${Number($("rv-frame").value)}`);
  $("rv-show3d-result").textContent = r.ok ? "shown — open the 3D view page" : `refused: ${r.data ? r.data.detail : r.status}`;
});
$("rv-open").addEventListener("click", () => open(Number($("rv-run").value)));
$("rv-compare").addEventListener("click", async () => {
  const r = await api("GET", `/api/compare?a=${Number($("rv-other").value)}&b=${Number($("rv-run").value)}`);
  $("rv-compare-result").textContent = r.ok
    ? `amplitude run ${r.data.b.run.id}: ${r.data.b.series.amplitude_mm.toFixed(3)} mm, run ${r.data.a.run.id}: ` +
      `${r.data.a.series.amplitude_mm.toFixed(3)} mm, ratio ${r.data.amplitude_ratio.toFixed(3)}`
    : `compare refused: ${r.data ? r.data.detail : r.status}`;
});
$("rv-comment-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  if (current === null) return;
  const r = await api("POST", `/api/runs/${current}/comments`, { text: $("rv-comment").value });
  if (r.ok) { $("rv-comment").value = ""; await comments(current); }
});
