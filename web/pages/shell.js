// The station shell: navigation, device chips, banners, control lease, e-stop (button and shortcut), alarms.
// Everything it shows comes from the station's state in lib/station.js (the event stream), redrawn on
// every event that changes it and replaced whole at each hello.
import { api } from "../lib/api.js";
import { $, el } from "../lib/dom.js";
import { clock } from "../lib/format.js";
import { canAck, connect, hasControl, isTech, leaseChanged, localAlarm, on, onLease, onLink, setDevices, station } from "../lib/station.js";

const ALARM_STATES = new Set(["lost", "stopped"]);
// The e-stop's keyboard shortcut: Esc twice within ESTOP_KEY_S seconds, on every page and from any field, for
// whoever sees the button (the first press shows a hint; one stray Esc stops nothing). Documented in the
// button's title and in docs/pages.md.
export const ESTOP_KEY_S = 1.5;

let shownPage = null;
function showPage() {
  const page = (location.hash || "#setup").slice(1);
  document.querySelectorAll("section[data-page]").forEach((s) => { s.hidden = s.dataset.page !== page; });
  if (shownPage !== page) window.scrollTo(0, 0);  // a page opens at its top
  shownPage = page;
  document.querySelectorAll("#nav a").forEach((a) => {
    if (a.getAttribute("href") === "#" + page) a.setAttribute("aria-current", "page");
    else a.removeAttribute("aria-current");
  });
  if (page === "view3d") {
    const f = $("viser-frame");
    if (!f.getAttribute("src")) f.setAttribute("src", f.dataset.src);
  }
}

// Chips show the station's word only while the link is up: with the link lost nothing on screen is current,
// so every chip turns grey "unknown" (the last state heard is kept in its tooltip) until the next hello.
function renderDevices() {
  const bad = [];
  const chips = Object.entries(station.devices).map(([name, h]) => {
    const chip = el("span");
    chip.dataset.device = name;
    const detail = h.detail ? " (" + h.detail + ")" : "";
    if (station.linkUp) {
      chip.className = "chip state-" + h.state;
      chip.textContent = `${name}: ${h.state}${detail}`;
      chip.title = chip.textContent;
      if (ALARM_STATES.has(h.state)) bad.push(`${name} ${h.state}${h.detail ? ": " + h.detail : ""}`);
    } else {
      chip.className = "chip state-unknown";
      chip.textContent = `${name}: unknown`;
      chip.title = `link to the station lost; last heard: ${h.state}${detail}`;
    }
    return chip;
  });
  $("devices").replaceChildren(...chips);
  const banner = $("device-banner");
  banner.hidden = bad.length === 0;
  banner.textContent = bad.length ? "Device problem — " + bad.join("; ") : "";
  $("rearm-button").hidden = !(station.linkUp && isTech() && hasControl() &&
    Object.values(station.devices).some((h) => h.state === "stopped"));
  renderRun();
}

// The run figure says what it measures: frames recorded of planned while recording and after the end
// (an aborted run is not "100 %"), from the recorder's own counts.
function renderRun() {
  const r = station.run || { state: "idle" };
  const out = $("run-state");
  if (!out) return;
  let text = r.state || "idle";
  if (r.frames_planned) text += ` ${r.frames_recorded} / ${r.frames_planned} frames`;
  else if (r.state === "recording" && r.progress != null) text += ` ${Math.round(r.progress * 100)} %`;
  if (r.run != null && r.state !== "idle") text = `run ${r.run} ${text}`;
  out.textContent = station.linkUp ? text : "run: unknown (link lost)";
  out.className = station.linkUp ? "run-" + (r.state || "idle") : "run-unknown";
}

function renderLease() {
  const h = station.lease.holder;
  $("control-state").textContent = h ? `Control: ${h}` : "Control: free";
  const b = $("control-button");
  b.hidden = !isTech();
  // short labels keep the header one row; the title says it in full
  b.textContent = hasControl() ? "Release" : (h ? "Take over" : "Take control");
  b.title = hasControl() ? "Release control" : (h ? `Take over control from ${h}` : "Take control of the rig");
  $("control-state").title = h ? `Control held by ${h}` : "Nobody holds control";
  renderDevices();
}

function renderAlarm(a) {
  const li = el("li", { className: "alarm-" + a.level + (a.acked_by ? " acked" : "") });
  if (a.id != null) li.dataset.alarm = a.id;
  li.appendChild(el("span", {}, `${clock(a.at)} ${a.text}`));
  if (a.acked_by) {
    li.appendChild(el("span", { className: "acked-by" }, ` — acknowledged by ${a.acked_by} at ${clock(a.acked_at)}`));
  } else if (a.id != null && a.level !== "info" && canAck()) {
    const b = el("button", { type: "button", className: "ack" }, "Acknowledge");
    b.addEventListener("click", async () => {
      b.disabled = true;
      const r = await api("POST", `/api/alarms/${a.id}/ack`);
      if (r.ok) acked({ id: a.id, by: r.data.acked_by, at: r.data.acked_at });
      else { b.disabled = false; b.title = `refused: ${r.status}`; }
    });
    li.appendChild(b);
  }
  return li;
}

function renderAlarms() {
  const list = [...station.alarms.values()].sort((x, y) => y.id - x.id);
  $("alarms").replaceChildren(...list.map(renderAlarm));
  renderAlarmCount();
}

function acked(ev) {
  const a = station.alarms.get(ev.id);
  if (a && !a.acked_by) { a.acked_by = ev.by; a.acked_at = ev.at; }
  const old = document.querySelector(`#alarms li[data-alarm="${ev.id}"]`);
  if (old && a) old.replaceWith(renderAlarm(a));
  renderAlarmCount();
}

function renderAlarmCount() {
  const n = [...station.alarms.values()].filter((a) => !a.acked_by && a.level !== "info").length;
  const b = $("alarm-count");
  b.hidden = n === 0;
  // "⚠ N" below 1200 px (the rest is .wide, hidden by the stylesheet), in full on wider screens
  b.replaceChildren(`⚠ ${n}`, el("span", { className: "wide" }, ` alarm${n === 1 ? "" : "s"} to acknowledge`));
  b.title = `${n} alarm${n === 1 ? "" : "s"} to acknowledge: show the alarms`;
}

on("hello", [], () => { renderAlarms(); });
on("health", [], renderDevices);
on("alarm", ["id", "level", "text", "at", "acked_by", "acked_at"], (a) => { $("alarms").prepend(renderAlarm(a)); renderAlarmCount(); });
on("alarm_ack", ["id", "by", "at"], acked);
on("run", [], renderRun);
onLink(() => renderDevices());
onLease(renderLease);  // hello and lease events, and the header's own take/release, end in leaseChanged

async function refreshDevices() {
  const r = await api("GET", "/api/devices");
  if (r.ok && station.linkUp) setDevices(r.data.devices);
}

async function estop() {
  const res = await api("POST", "/api/estop");
  if (!res.ok) localAlarm("error", `emergency stop refused: ${res.status}`);
  await refreshDevices();
}

export async function start() {
  const r = await api("GET", "/api/me");
  if (r.status === 401) { location.assign("/login"); return; }
  station.me = r.data;
  $("who").textContent = `${station.me.name} (${station.me.role})`;
  $("who-name").textContent = station.me.name;
  $("who-name").title = `signed in as ${station.me.name} (${station.me.role})`;
  document.addEventListener("click", (e) => {  // the user menu closes on a click elsewhere
    const menu = $("user-menu");
    if (menu.open && !menu.contains(e.target)) menu.open = false;
  });
  const stop = $("estop");
  stop.hidden = !isTech();
  stop.title = "Emergency stop of the wavemaker, the trigger and every device (keyboard: Esc twice)";
  stop.addEventListener("click", estop);
  let firstEsc = 0, hintTimer = null;
  document.addEventListener("keydown", (e) => {
    if (e.key !== "Escape" || stop.hidden || e.repeat) return;
    const now = performance.now();
    const hint = $("estop-hint");
    if (now - firstEsc <= ESTOP_KEY_S * 1000) {
      firstEsc = 0; hint.hidden = true; clearTimeout(hintTimer);
      e.preventDefault();
      estop();
      return;
    }
    firstEsc = now; hint.hidden = false;
    clearTimeout(hintTimer);
    hintTimer = setTimeout(() => { hint.hidden = true; }, ESTOP_KEY_S * 1000);
  });
  $("control-button").addEventListener("click", async () => {
    const res = hasControl() ? await api("POST", "/api/control/release")
      : await api("POST", "/api/control/take", { handover: station.lease.holder !== null, reason: "from the web shell" });
    if (res.ok) leaseChanged(res.data);
  });
  $("rearm-button").addEventListener("click", async () => { await api("POST", "/api/devices/rearm"); await refreshDevices(); });
  $("alarm-count").addEventListener("click", () => $("alarms-section").scrollIntoView());
  $("logout-button").addEventListener("click", async () => { await api("POST", "/api/logout"); location.assign("/login"); });
  leaseChanged();  // pages' buttons follow who is signed in
  window.addEventListener("hashchange", showPage);
  showPage();
  connect();
  const cfg = await api("GET", "/api/config");
  if (cfg.ok) $("config").textContent = JSON.stringify(cfg.data.config, null, 2);
}
