// Record page: start/stop a run, live frame counters from the event stream, campaign checklist.
"use strict";
(() => {
  const $ = (id) => document.getElementById(id);
  const msg = (t) => { $("rec-message").textContent = t; };
  document.addEventListener("tankside-event", (e) => {
    const ev = e.detail;
    if (ev.type === "record.progress") {
      $("rec-progress").textContent = `frames ${ev.frames_recorded} / ${ev.frames_planned}, dropped ${ev.frames_dropped}, reconstructed ${ev.reconstructed}`;
    } else if (ev.type === "run" && ev.reason !== undefined && ev.state !== "recording") {
      msg(`run ${ev.run} ${ev.state}${ev.reason ? ": " + ev.reason : ""}`);
    }
  });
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
    if (runId) body.run_id = runId;
    const r = await api("POST", "/api/record", body);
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
  $("camp-load").addEventListener("click", async () => {
    const r = await api("GET", `/api/campaigns/${Number($("camp-id").value)}`);
    const list = $("camp-list");
    list.replaceChildren();
    if (!r.ok) { $("camp-progress").textContent = r.data ? r.data.detail : "not found"; return; }
    const c = r.data;
    nextRun = c.next ? c.next.run_id : null;
    $("camp-next").hidden = nextRun === null;
    $("camp-progress").textContent = `${c.name}: ${c.done} of ${c.total} complete` +
      (c.next ? `; next: run ${c.next.run_id} (${c.next.role})` : "; all done");
    for (const it of c.items.slice(0, 200)) {
      const li = document.createElement("li");
      li.className = "state-" + it.state;
      const ref = it.reference_run_id ? ` — reference run ${it.reference_run_id}` : "";
      li.textContent = `run ${it.run_id} [${it.state}] ${it.role}: ${JSON.stringify(it.factors)}${ref}`;
      list.appendChild(li);
    }
  });
})();
