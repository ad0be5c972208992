// Sign-in page: name and password; refusals in the station's words. The form is handled from the first moment
// (a submit before the pre-session CSRF cookie has arrived waits for it, never falls through to a plain GET).
import { api } from "../lib/api.js";

const csrf = fetch("/api/login", { credentials: "same-origin" });  // sets the pre-session CSRF cookie
const form = document.getElementById("login-form");
form.addEventListener("submit", async (ev) => {
  ev.preventDefault();
  const err = document.getElementById("login-error");
  err.textContent = "";
  await csrf.catch(() => null);
  const r = await api("POST", "/api/login", {
    name: document.getElementById("name").value,
    password: document.getElementById("password").value,
  });
  if (r.ok) { window.location.assign("/"); return; }
  err.textContent = (r.data && r.data.detail) ? String(r.data.detail) : `sign-in failed (${r.status})`;
});
