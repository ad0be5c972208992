// Sign-in page: the pre-session CSRF cookie, then name and password; refusals in the station's words.
import { api } from "../lib/api.js";

(async () => {
  await fetch("/api/login", { credentials: "same-origin" }); // sets the pre-session CSRF cookie
  const form = document.getElementById("login-form");
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const err = document.getElementById("login-error");
    err.textContent = "";
    const r = await api("POST", "/api/login", {
      name: document.getElementById("name").value,
      password: document.getElementById("password").value,
    });
    if (r.ok) { window.location.assign("/"); return; }
    err.textContent = (r.data && r.data.detail) ? String(r.data.detail) : `sign-in failed (${r.status})`;
  });
})();
