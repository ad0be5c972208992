// The station's HTTP API from the pages: CSRF-carrying fetch, WebSocket URLs, refusal texts.
// A refusal's `detail` is shown in the station's own words: formatDetail turns FastAPI's validation lists and
// the domain errors' {message, value, unit, limit} objects into one line.

export function readCookie(name) {
  const m = document.cookie.split("; ").find((c) => c.startsWith(name + "="));
  return m ? decodeURIComponent(m.slice(name.length + 1)) : "";
}

// → { ok, status, data } (data: the parsed JSON answer, or null); never throws on an HTTP error status.
export async function api(method, path, body) {
  const opts = { method, headers: { "X-CSRF-Token": readCookie("tankside_csrf") }, credentials: "same-origin" };
  if (body !== undefined) {
    opts.headers["Content-Type"] = "application/json";
    opts.body = JSON.stringify(body);
  }
  const r = await fetch(path, opts);
  let data = null;
  try { data = await r.json(); } catch (e) { data = null; }
  return { ok: r.ok, status: r.status, data };
}

// ws:// or wss:// URL of a station path, following the page's own scheme.
export function wsUrl(path) {
  return (location.protocol === "https:" ? "wss://" : "ws://") + location.host + path;
}

// One line for a refusal's detail: a validation list ("field: message (got value)"), a domain error's message,
// or the text itself.
export function formatDetail(d) {
  if (Array.isArray(d)) {
    return d.map((e) => `${(e.loc || []).slice(1).join(".")}: ${e.msg}` +
      `${e.input !== undefined && typeof e.input !== "object" ? ` (got ${e.input})` : ""}`).join("; ");
  }
  if (d && typeof d === "object") return d.message || JSON.stringify(d);
  return String(d);
}

// The detail of an answer r from api(), or "HTTP status" when it carries none.
export function refusal(r) {
  return r.data && r.data.detail !== undefined ? formatDetail(r.data.detail) : `HTTP ${r.status}`;
}
