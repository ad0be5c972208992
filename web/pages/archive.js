// Archive page: search and filter runs; a row opens the run in Review.
import { api } from "../lib/api.js";
import { $ } from "../lib/dom.js";
import { openRun } from "./review.js";

async function search() {
  const p = new URLSearchParams();
  for (const [k, id] of [["session", "f-session"], ["state", "f-state"], ["waveform", "f-waveform"],
    ["tag", "f-tag"], ["since", "f-since"], ["q", "f-q"]]) if ($(id).value) p.set(k, $(id).value);
  const r = await api("GET", "/api/runs?" + p.toString());
  const body = $("runs-table").querySelector("tbody");
  body.replaceChildren();
  if (!r.ok) return;
  for (const run of r.data.runs) {
    const tr = document.createElement("tr");
    tr.dataset.run = run.id;
    tr.className = "state-" + run.state;
    for (const v of [run.id, run.session, run.state, run.frames_recorded, run.frames_dropped, run.waveform,
      run.started || "", run.reason]) {
      const td = document.createElement("td");
      td.textContent = v;
      tr.appendChild(td);
    }
    tr.addEventListener("click", () => { $("rv-run").value = run.id; location.hash = "#review"; openRun(run.id); });
    body.appendChild(tr);
  }
  const rp = await api("GET", "/api/reprocess");
  if (rp.ok && rp.data.session) $("reprocess-status").textContent = `reprocessing ${rp.data.session}: ${rp.data.done} / ${rp.data.total}`;
}
$("archive-filter").addEventListener("submit", (e) => { e.preventDefault(); search(); });
window.addEventListener("hashchange", () => { if (location.hash === "#archive") search(); });
if (location.hash === "#archive") search();
