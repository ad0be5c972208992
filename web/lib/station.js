// The station as the pages know it: who is signed in, the control lease, device health, the run, alarms and
// whether the live link is up — all of it from the event stream (/api/events), applied here before any page
// hears of an event, and replaced whole by every `hello` (so a reconnect puts the truth back on screen).
//
// Pages listen with on(type, fields, handler): `type` is an event type of the station's schema
// (server/live/events.py, exported to web/lib/events.json) and `fields` the top-level fields the handler reads.
// The handler gets an object holding only those fields (the rest are not delivered), so the list is what the
// page really uses; tests/web/test_event_schema.py checks every on(...) in web/ against the schema: a page that
// listens for an event the station never sends, or reads a field the event does not have, fails that test.
// Keep each call's type and field list literal (a string and an array of strings).
//
// onLink(handler(up)) hears the link go down and come back; onLease(handler()) hears the lease (or the
// signed-in user) change, after the header has been redrawn.

export const station = {
  me: null,                 // { name, role } of the signed-in user
  lease: { holder: null },  // who holds control
  devices: {},              // name → { state, detail, … } as the station reports it
  run: { state: "idle" },   // the recorder's last `run` event
  alarms: new Map(),        // id → alarm (with acked_by / acked_at once acknowledged)
  linkUp: false,            // false from a lost link until the next hello
  lastMessage: 0,
};

export const isTech = () => !!station.me && station.me.role === "technician";
export const hasControl = () => !!station.me && station.lease.holder === station.me.name;
export const canAck = () => !!station.me && (station.me.role === "technician" || station.me.role === "admin");

const listeners = new Map();  // type → [{ fields, handler }]
const linkListeners = [];
const leaseListeners = [];

export function on(type, fields, handler) {
  if (!Array.isArray(fields)) throw new TypeError(`listener of ${type}: give the fields the handler reads as an array`);
  if (!listeners.has(type)) listeners.set(type, []);
  listeners.get(type).push({ fields, handler });
}
export function onLink(handler) { linkListeners.push(handler); }
export function onLease(handler) { leaseListeners.push(handler); }

function pick(ev, fields) {
  const out = { type: ev.type };
  for (const f of fields) if (f in ev) out[f] = ev[f];
  return out;
}

function deliver(ev) {
  for (const { fields, handler } of listeners.get(ev.type) || []) {
    try { handler(pick(ev, fields)); } catch (err) { console.error(`handler of ${ev.type} failed`, err); }
  }
}

export function leaseChanged(lease) {
  if (lease) station.lease = lease;
  for (const h of leaseListeners) h();
}

function setLink(up) {
  if (station.linkUp === up) return;
  station.linkUp = up;
  for (const h of linkListeners) h(up);
}

// The store's own reading of the events (before the pages'), declared like any page's.
on("hello", ["health", "lease", "run", "alarms"], (ev) => {
  station.devices = ev.health;
  station.lease = ev.lease;
  station.run = ev.run || { state: "idle" };
  station.alarms = new Map(ev.alarms.filter((a) => a.id != null).map((a) => [a.id, a]));
});
on("health", ["devices"], (ev) => { station.devices = ev.devices; });
on("lease", ["holder", "since"], (ev) => { station.lease = { holder: ev.holder, since: ev.since }; });
on("alarm", ["id", "level", "text", "at", "acked_by", "acked_at"], (ev) => { if (ev.id != null) station.alarms.set(ev.id, ev); });
on("alarm_ack", ["id", "by", "at"], (ev) => {
  const a = station.alarms.get(ev.id);
  if (a && !a.acked_by) { a.acked_by = ev.by; a.acked_at = ev.at; }
});
on("run", ["state", "run", "progress", "frames_recorded", "frames_planned", "reason"], (ev) => { station.run = ev; });

// An alarm raised by the page itself (a refused e-stop): shown like the station's, never acknowledged.
export function localAlarm(level, text) {
  deliver({ type: "alarm", id: null, level, text, at: Date.now() / 1000, acked_by: null, acked_at: null });
}

// The devices as the station sees them now (after an e-stop or re-arm the answer is the truth at once).
export function setDevices(devices) {
  station.devices = devices;
  deliver({ type: "health", devices });
}

function receive(ev) {
  station.lastMessage = Date.now();
  if (ev.type === "hello") setLink(true);
  deliver(ev);
  if (ev.type === "hello" || ev.type === "lease") leaseChanged();
}

let socket = null;
let retry = 500;

function lost() {
  const banner = document.getElementById("link-banner");
  if (banner) banner.hidden = false;
  setLink(false);
}

// Open the event stream (and keep it open: reconnects with back-off; 3 missed heartbeats count as lost).
export function connect() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/api/events");
  socket = ws;
  ws.onopen = () => {
    retry = 500; station.lastMessage = Date.now();
    const banner = document.getElementById("link-banner");
    if (banner) banner.hidden = true;
  };
  ws.onmessage = (m) => receive(JSON.parse(m.data));
  ws.onclose = () => {
    lost();
    if (socket === ws) setTimeout(connect, retry);
    retry = Math.min(retry * 2, 5000);
  };
}

setInterval(() => {
  if (socket && socket.readyState === WebSocket.OPEN && Date.now() - station.lastMessage > 6500) {
    lost();
    socket.close();
  }
}, 1000);
