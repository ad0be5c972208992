"""``tankside bench soak``: the station under a lab's load (wave runs, probe routines, the e-stop), measured outside.

A real ``tankside serve`` (its own process, the simulated rig, a fresh data directory) is driven through its
HTTP API the way the pages drive it, while ``busy`` processes spin on the CPUs, ``pollers`` clients poll
``/api/runs``, ``/api/devices`` and ``/api/record``, ``readers`` clients read maps, series and exports of a
finished run, and (``browser``) headless Chromium keeps the Record page and the 3D view open.  It reports
every run's outcome, board faults (UNDERRUN, WATCHDOG), 5xx answers, whether the station stayed alive, the
least motion left in the board's queue in any run (``worst_queue_s``, board seconds) and the e-stop time.
Each run also reports the CPU its acquisition took (``station_cores``: the station's process, every thread —
recorder, live reconstruction, live views, events, HTTP — over the run's wall time; ``device_cores``: its child
processes by name, the simulated board and cameras, which stand in for hardware).  ``mode``, ``width`` ×
``height`` and ``grid`` set the station's simulated cameras (the rig file's ``[sim]``), e.g. the thesis'
2048×1536 at 125 fps in dots mode; ``plan="none"`` records ``still_s`` seconds of still water with no plan.

Everything stays on 127.0.0.1; every loop is bounded by the runs asked for and stops by itself.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
from tankside.drivers.sim_board import CABLE_ENV, die_with_parent
from tankside.sessions.archive import run_files as rf

PASSWORD = "soak test password 4d9e"
BUSY = "while True: pass"
START_TIMEOUT_S = 180.0  # a loaded machine imports the station slowly


@dataclass
class SoakSettings:
    """What to run: ``runs`` wave recordings of ``plan`` (regular: 2 Hz, 3 mm, 16 cycles; jonswap: 60 s) at
    ``fps``, ``probe_routines`` 53-point probe calibrations, then ``estop`` (one recording e-stopped 2 s in)."""

    runs: int = 20
    plan: str = "regular"
    fps: float = 100.0
    probe_routines: int = 0
    busy: int = 2
    pollers: int = 10
    readers: int = 0
    browser: bool = False
    drive: str = "api"  # "browser": recordings, probe routines and the e-stop started by clicks in the pages
    estop: bool = True
    sim_speed: float = 1.0
    prerender: bool = True  # the simulated cameras render before each run: the soak measures the station, not them
    mode: str = "raw"  # raw | dots (centroids + every 10th frame)
    width: int = 320  # the simulated cameras' image, px (the rig file's [sim])
    height: int = 240
    grid: str = "9x14"  # the simulated projected grid, ROWSxCOLS
    still_s: float = 60.0  # plan "none": seconds of still water a run records
    keep: Path | None = None  # keep the data directory here (default: a temporary one, removed)


@dataclass
class _Tally:
    statuses: Counter[int] = field(default_factory=Counter)
    errors: list[str] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, status: int, what: str) -> None:
        with self.lock:
            self.statuses[status] += 1
            if status >= 500 and len(self.errors) < 20:
                self.errors.append(f"{status} {what}")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _tankside() -> list[str]:
    exe = Path(sys.executable).parent / "tankside"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "tankside.server.cli"]


def _client(base: str, name: str) -> httpx.Client:
    c = httpx.Client(base_url=base, timeout=30.0)
    csrf = c.get("/api/login").json()["csrf"]
    r = c.post("/api/login", json={"name": name, "password": PASSWORD}, headers={"X-CSRF-Token": csrf})
    r.raise_for_status()
    c.headers["X-CSRF-Token"] = str(r.json()["csrf"])
    return c


def write_plan(data: Path, kind: str) -> tuple[str, float]:
    """The plan file (relative to the data dir) and its duration, s, planned as the Wavemaker page plans
    (regular: 2 Hz, 3 mm, 16 cycles with a 2-cycle ramp; jonswap: Hm0 4 mm, Tp 0.8 s, 60 s)."""
    from tankside.pipeline.wavemaker.rig import WavemakerRig
    from tankside.server.routes.wave_request import Refused, WaveRequest, plan_request

    reqs = {
        "regular": WaveRequest(type="regular", freq_hz=2.0, amp_mm=3.0, cycles=16, ramp_cycles=2),
        "jonswap": WaveRequest(type="jonswap", hs_mm=4.0, tp_s=0.8, duration_s=60.0, seed=1),
    }
    if kind not in reqs:
        raise ValueError(f"plan {kind!r}: regular, jonswap or none")
    try:
        plan = plan_request(reqs[kind], WavemakerRig.from_toml(None), data).plan
    except Refused as exc:
        raise ValueError(f"plan {kind}: {exc.body}") from None
    (data / "plans").mkdir(parents=True, exist_ok=True)
    plan.write_csv(data / "plans" / f"{kind}.csv")
    return f"plans/{kind}.csv", plan.duration_us / 1e6


class Station:
    """``tankside serve`` on a free port of 127.0.0.1 with its own data directory."""

    def __init__(self, data: Path, sim_speed: float, sim: dict[str, int] | None = None) -> None:
        self.data, self.port = data, _free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        cfg = data / "rig.toml"
        extra = "".join(f"{k} = {v}\n" for k, v in (sim or {}).items())
        cfg.write_text(f'[station]\ndata_dir = "{data}"\n' + (f"[sim]\n{extra}" if extra else ""))
        subprocess.run(
            [
                *_tankside(),
                "user",
                "add",
                "tech",
                "--role",
                "technician",
                "--password-stdin",
                "--data",
                str(data),
                "--config",
                str(cfg),
            ],
            input=PASSWORD + "\n",
            text=True,
            check=True,
            capture_output=True,
        )
        self.log = open(data / "station.log", "w")  # closed in stop()
        env = {**os.environ, "TANKSIDE_SIM_SPEED": repr(sim_speed)}
        self.proc = subprocess.Popen(
            [*_tankside(), "serve", "--data", str(data), "--config", str(cfg), "--port", str(self.port)],
            stdout=self.log,
            stderr=subprocess.STDOUT,
            env=env,
            preexec_fn=die_with_parent,
        )  # never outlives the soak, killed or not
        end = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < end and self.alive:
            try:
                if httpx.get(f"{self.base}/api/health", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                time.sleep(0.2)
        self.stop()
        raise RuntimeError(
            f"station did not answer /api/health within {START_TIMEOUT_S:g} s (log: {data / 'station.log'})"
        )

    @property
    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> None:
        if self.alive:
            self.proc.terminate()
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()


def _poll(base: str, tally: _Tally, stop: threading.Event, paths: list[str]) -> None:
    c = _client(base, "tech")
    try:
        while not stop.is_set():
            for path in paths:
                try:
                    r = c.get(path)
                    tally.add(r.status_code, path)
                except httpx.HTTPError as exc:
                    tally.add(599, f"{path}: {exc}")
            stop.wait(0.2)
    finally:
        c.close()


def _read(base: str, run_id: int, tally: _Tally, stop: threading.Event) -> None:
    paths = [f"/api/runs/{run_id}/maps", f"/api/runs/{run_id}/series", f"/api/runs/{run_id}"]
    c = _client(base, "tech")
    try:
        while not stop.is_set():
            for path in paths:
                try:
                    tally.add(c.get(path).status_code, path)
                except httpx.HTTPError as exc:
                    tally.add(599, f"{path}: {exc}")
            try:
                r = c.get(f"/api/runs/{run_id}/export/netcdf")
                tally.add(r.status_code, "export")
            except httpx.HTTPError as exc:
                tally.add(599, f"export: {exc}")
            stop.wait(0.1)
    finally:
        c.close()


def _browser(base: str, stop: threading.Event, notes: list[str]) -> None:
    """Headless Chromium with the Record page and the 3D view open until ``stop``."""
    from playwright.sync_api import sync_playwright

    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        notes.append("browser: no chromium on PATH")
        return
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, args=["--no-sandbox", "--disable-gpu"])
        try:
            ctx = b.new_context(viewport={"width": 1366, "height": 900})
            page = ctx.new_page()
            page.goto(f"{base}/login")
            page.fill("#name", "tech")
            page.fill("#password", PASSWORD)
            page.click("button[type=submit]")
            page.wait_for_url(f"{base}/**", timeout=30_000)
            page.goto(f"{base}/#record")
            view = ctx.new_page()
            view.goto(f"{base}/viser/")
            notes.append("browser: Record page and 3D view open")
            while not stop.wait(1.0):
                page.evaluate("1")  # keep both pages live (their event streams run meanwhile)
        finally:
            b.close()


class _Pages:
    """A technician's Chromium, signed in, holding the pages that start what moves: the Record page (which
    shows the live surface while it records), the Probes page and the header's E-STOP, with the 3D view open
    in a second tab throughout.  Used from the thread that made it (Playwright's sync API)."""

    def __init__(self, base: str, notes: list[str]) -> None:
        from playwright.sync_api import sync_playwright

        exe = shutil.which("chromium") or shutil.which("chromium-browser")
        if exe is None:
            raise RuntimeError("drive=browser needs Debian's chromium on PATH (apt-get install chromium)")
        self.base, self.notes = base, notes
        self._pw = sync_playwright().start()
        self._b = self._pw.chromium.launch(executable_path=exe, args=["--no-sandbox", "--disable-gpu"])
        ctx = self._b.new_context(viewport={"width": 1366, "height": 900})
        self.page = ctx.new_page()
        self.page.set_default_timeout(60_000)  # a saturated 2-core machine
        self.page.goto(f"{base}/login")
        self.page.fill("#name", "tech")
        self.page.fill("#password", PASSWORD)
        self.page.click("button[type=submit]")
        self.page.wait_for_selector("#estop:not([hidden])")
        self.view = ctx.new_page()
        self.view.goto(f"{base}/viser/")
        notes.append("browser: signed in; the Record page and the 3D view open; runs started by clicks")

    def _open(self, page: str) -> None:
        self.page.click(f"nav a[href='#{page}']")
        self.page.wait_for_selector(f"#page-{page}:not([hidden])")

    def _click_for(self, selector: str, path: str) -> tuple[int, dict[str, Any]]:
        """Click ``selector`` (waiting until it is enabled) and return the status and JSON body of the
        ``POST path`` the page sends for it."""
        self.page.wait_for_selector(f"{selector}:not([disabled])")
        with self.page.expect_response(lambda r: r.url.endswith(path) and r.request.method == "POST") as info:
            self.page.click(selector)
        r = info.value  # (a form the browser finds invalid sends nothing: the wait above times out)
        try:
            body = r.json()
        except Exception:  # a non-JSON answer is reported as its text
            body = {"text": r.text()[:500]}
        return r.status, body if isinstance(body, dict) else {"body": body}

    def record(self, body: dict[str, Any]) -> tuple[int, dict[str, Any]]:
        """Fill the Record page's form as a technician does and press Start recording."""
        self._open("record")
        self.page.fill("#rec-session", str(body["session"]))
        self.page.fill("#rec-plan", str(body["plan_path"]))
        self.page.fill("#rec-duration", f"{math.ceil(body['duration_s'] * 10) / 10:.1f}")  # the field's 0.1 s step
        self.page.fill("#rec-fps", f"{body['fps']:g}")
        return self._click_for("#rec-start", "/api/record")

    def probe_routine(self) -> tuple[int, dict[str, Any]]:
        """Press Start calibration on the Probes page (its defaults are the thesis' 53-point routine)."""
        self._open("probes")
        return self._click_for("#pr-start", "/api/probes/calibrate")

    def accept_probe(self) -> int:
        return self._click_for("#pr-accept", "/api/probes/calibration/accept")[0]

    def estop(self) -> tuple[int, dict[str, Any]]:
        """Press the header's EMERGENCY STOP."""
        return self._click_for("#estop", "/api/estop")

    def close(self) -> None:
        try:
            self._b.close()
        finally:
            self._pw.stop()


def _cpu_s(pid: int) -> dict[int, tuple[str, float]]:
    """CPU seconds (user + system, every thread) of ``pid`` and its descendants, by pid: (name, seconds)."""
    tick = os.sysconf("SC_CLK_TCK")
    out: dict[int, tuple[str, float]] = {}
    todo = [pid]
    while todo:
        p = todo.pop()
        try:
            stat = Path(f"/proc/{p}/stat").read_text()
            kids = [int(k) for t in Path(f"/proc/{p}/task").iterdir() for k in (t / "children").read_text().split()]
        except (OSError, ValueError):
            continue  # ended meanwhile
        name, rest = stat[stat.index("(") + 1 : stat.rindex(")")], stat[stat.rindex(")") + 2 :].split()
        out[p] = (name, (int(rest[11]) + int(rest[12])) / tick)  # utime, stime (fields 14, 15)
        todo.extend(kids)
    return out


def _cores(pid: int, before: dict[int, tuple[str, float]], wall_s: float) -> dict[str, Any]:
    """Cores used since ``before`` (:func:`_cpu_s`): the station's own process, and its children by name."""
    now = _cpu_s(pid)
    devices: dict[str, float] = {}
    for p, (name, cpu) in now.items():
        if p != pid:
            devices[name] = devices.get(name, 0.0) + (cpu - before.get(p, (name, 0.0))[1]) / wall_s
    own = (now.get(pid, ("", 0.0))[1] - before.get(pid, ("", 0.0))[1]) / wall_s
    return {"station_cores": round(own, 3), "device_cores": {k: round(v, 3) for k, v in devices.items()}}


def _wait_run(c: httpx.Client, timeout_s: float, products: bool = False) -> dict[str, Any]:
    """The current run once it has ended (its acquisition over: the next recording may start while its products
    are made in their own process), or once its products are made too (``products``)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        st = c.get("/api/record").json()
        run = st["run"]
        if run and run["state"] not in ("planned", "recording"):
            if not products or (not st["running"] and run["id"] not in st.get("products_pending", [])):
                return dict(run)
        time.sleep(0.2)
    raise RuntimeError(f"a recording did not end within {timeout_s:.0f} s")


def _wait_products(c: httpx.Client, timeout_s: float) -> float:
    """Seconds until no run's products are still being made (``timeout_s`` at most)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        st = c.get("/api/record").json()
        if not st["running"] and not st.get("products_pending"):
            break
        time.sleep(0.5)
    return time.monotonic() - t0


def _motor(data: Path, run: dict[str, Any]) -> dict[str, Any]:
    from tankside.sessions.archive.journal import Journal

    for r in Journal.read(data / run["directory"] / rf.JOURNAL) if run.get("directory") else []:
        if r.get("k") == "event" and r.get("name") in ("motor_done", "motor_failed"):
            return dict(r.get("detail", {}))
    return {}


def _faults(text: str) -> Counter[str]:
    return Counter(f for f in ("UNDERRUN", "WATCHDOG", "TRAVEL", "HOMING") if f in text)


def run_soak(s: SoakSettings) -> dict[str, Any]:
    """Run the soak (see module docstring); returns the report."""
    if s.drive not in ("api", "browser"):
        raise ValueError(f"drive {s.drive!r}: api or browser")
    data = Path(tempfile.mkdtemp(prefix="tankside-soak-")) if s.keep is None else s.keep
    data.mkdir(parents=True, exist_ok=True)
    if s.plan == "none" and s.estop:
        raise ValueError("plan none moves nothing, so there is no motion to e-stop: run it with estop off")
    if s.mode not in ("raw", "dots"):
        raise ValueError(f"mode {s.mode!r}: raw or dots")
    try:
        rows, cols = (int(v) for v in s.grid.lower().split("x"))
    except ValueError:
        raise ValueError(f"grid {s.grid!r}: ROWSxCOLS such as 27x50") from None
    plan_path, plan_s = write_plan(data, s.plan) if s.plan != "none" else (None, s.still_s)
    sim = {"width_px": s.width, "height_px": s.height, "grid_rows": rows, "grid_cols": cols}
    station = Station(data, s.sim_speed, sim)  # up first: the load starts once it answers
    busy = [subprocess.Popen([sys.executable, "-c", BUSY], preexec_fn=die_with_parent) for _ in range(s.busy)]
    tally, stop, notes = _Tally(), threading.Event(), []  # type: ignore[var-annotated]
    threads: list[threading.Thread] = []
    outcomes: list[dict[str, Any]] = []
    faults: Counter[str] = Counter()
    probes: list[dict[str, Any]] = []
    estop: dict[str, Any] = {}
    products_wait_s: float | None = None
    pages: _Pages | None = None
    t_start, load_start = time.monotonic(), os.getloadavg()
    try:
        c = _client(station.base, "tech")
        c.post("/api/control/take", json={}).raise_for_status()
        for _ in range(s.pollers):
            threads.append(
                threading.Thread(
                    target=_poll,
                    args=(station.base, tally, stop, ["/api/runs", "/api/devices", "/api/record"]),
                    daemon=True,
                )
            )
        if s.drive == "browser":
            pages = _Pages(station.base, notes)
        elif s.browser:
            threads.append(threading.Thread(target=_browser, args=(station.base, stop, notes), daemon=True))
        for t in threads:
            t.start()
        body = {
            "session": "soak",
            "plan_path": plan_path,
            "duration_s": round(plan_s + 3.0, 3) if plan_path else plan_s,
            "fps": s.fps,
            "preroll_s": 0.5,
            "prerender": s.prerender,
            "mode": s.mode,
        }
        for i in range(s.runs):
            status, answer = pages.record(body) if pages else _post(c, "/api/record", body)
            tally.add(status, "POST /api/record")
            if status != 202:
                outcomes.append({"run": None, "state": f"refused {status}", "reason": json.dumps(answer)})
                continue
            cpu0, t_cpu = _cpu_s(station.proc.pid), time.monotonic()
            # until its acquisition is over: its products are made in their own process beside the next run (in
            # the station's process they took 9 min for a 60 s run at 100 fps with two busy CPUs and a browser); the
            # readers read the first run, so that one is waited for until its products are made too
            run = _wait_run(c, plan_s + 1800)
            cpu = _cores(station.proc.pid, cpu0, time.monotonic() - t_cpu)
            if i == 0 and s.readers:
                run = _wait_run(c, 1800, products=True)
            motor = _motor(data, run)
            outcomes.append(
                {
                    "run": run["id"],
                    "state": run["state"],
                    "reason": run["reason"],
                    "frames_recorded": run["frames_recorded"],
                    "frames_dropped": run["frames_dropped"],
                    "executed_steps": motor.get("executed_steps"),
                    "planned_steps": motor.get("planned"),
                    "min_queue_s": motor.get("min_queue_s"),
                    "tx_gap_max_ms": motor.get("tx_gap_max_ms"),
                    **cpu,
                }
            )
            faults.update(_faults(run["reason"] or ""))
            outcomes[-1]["plan_played"] = motor.get("executed_steps") is not None and motor.get(
                "executed_steps"
            ) == motor.get("planned")
            if i == 0 and s.readers:  # the first finished run is what the readers read while the others record
                for _ in range(s.readers):
                    t = threading.Thread(target=_read, args=(station.base, run["id"], tally, stop), daemon=True)
                    t.start()
                    threads.append(t)
            if run["state"] != "complete":  # a fault leaves the wavemaker stopped, off home: as a technician would
                outcomes[-1]["recovery"] = _recover(c)
        for _ in range(s.probe_routines):
            probes.append(_probe_routine(c, faults, pages))
        if s.estop:
            estop = _estop(c, body, pages, data)
        products_wait_s = round(_wait_products(c, 1800), 1)  # the runs' products, made beside the later runs
        for o in outcomes:
            if o["run"] is not None:
                o["products"] = sorted(c.get(f"/api/runs/{o['run']}").json().get("products", {}))
    finally:
        if pages is not None:
            pages.close()
        alive = station.alive
        stop.set()
        for t in threads:
            if t.ident is not None:  # started
                t.join(timeout=30)
        station.stop()
        for b in busy:
            b.kill()
            b.wait()
    queues = [o["min_queue_s"] for o in outcomes if isinstance(o.get("min_queue_s"), (int, float))]
    report = {
        "settings": {k: (str(v) if isinstance(v, Path) else v) for k, v in s.__dict__.items()},
        "sim_cable": os.environ.get(CABLE_ENV, "socket"),  # the firmware simulator's serial cable
        "plan_s": round(plan_s, 3),
        "runs": len(outcomes),
        "complete": sum(o["state"] == "complete" for o in outcomes),
        "plan_played": sum(bool(o.get("plan_played")) for o in outcomes),
        "outcomes": outcomes,
        "probe_routines": probes,
        "faults": dict(faults),
        "underrun": faults["UNDERRUN"],
        "watchdog": faults["WATCHDOG"],
        "http": {str(k): v for k, v in sorted(tally.statuses.items())},
        "http_5xx": sum(v for k, v in tally.statuses.items() if k >= 500),
        "http_5xx_examples": tally.errors,
        "station_alive": alive,
        "worst_queue_s": min(queues) if queues else None,
        "station_cores_max": max((o["station_cores"] for o in outcomes if "station_cores" in o), default=None),
        "worst_tx_gap_ms": max(
            (o["tx_gap_max_ms"] for o in outcomes if o.get("tx_gap_max_ms") is not None), default=None
        ),
        "median_min_queue_s": statistics.median(queues) if queues else None,
        "estop": estop,
        "products_wait_s": products_wait_s,  # after the last run and the e-stop, until every product was made
        "with_surface": sum("surface" in o.get("products", []) for o in outcomes),
        "notes": notes,
        "wall_s": round(time.monotonic() - t_start, 1),
        "data_dir": str(data),
        "load_average": {"start": load_start, "end": os.getloadavg(), "cpus": os.cpu_count()},
    }
    if s.keep is None:
        shutil.rmtree(data, ignore_errors=True)
    return report


def _recover(c: httpx.Client) -> dict[str, Any]:
    """Re-arm and press Home (the Wavemaker page), then wait for the homing to end; returns what each answered
    and the page's state at the end (``idle`` with "homed", or why not)."""
    rearm = c.post("/api/devices/rearm").status_code
    home = c.post("/api/wavemaker/home")
    state: dict[str, Any] = {}
    if home.status_code == 200:
        end = time.monotonic() + 120
        while time.monotonic() < end:
            state = c.get("/api/wavemaker/state").json()
            if state.get("state") != "homing":
                break
            time.sleep(0.2)
    return {
        "rearm": rearm,
        "home": home.status_code,
        "home_detail": "" if home.status_code == 200 else home.text[:300],
        "state": state.get("state"),
        "message": state.get("message"),
    }


def _post(c: httpx.Client, path: str, body: dict[str, Any]) -> tuple[int, dict[str, Any]]:
    r = c.post(path, json=body)
    try:
        answer = r.json()
    except ValueError:
        answer = {"text": r.text[:500]}
    return r.status_code, answer if isinstance(answer, dict) else {"body": answer}


def _probe_routine(c: httpx.Client, faults: Counter[str], pages: _Pages | None) -> dict[str, Any]:
    """The thesis' 53-point routine, from the Probes page (``pages``) or its route; accepted when fitted."""
    status, answer = pages.probe_routine() if pages else _post(c, "/api/probes/calibrate", {"probe": "probe0"})
    if status != 200:
        return {"state": f"refused {status}", "message": json.dumps(answer)}
    end = time.monotonic() + 3600
    st: dict[str, Any] = {}
    while time.monotonic() < end:
        st = c.get("/api/probes/calibration").json()
        if st["state"] not in ("running",):
            break
        time.sleep(1.0)
    faults.update(_faults(st.get("message", "")))
    out = {"state": st.get("state"), "points": len(st.get("points", [])), "message": st.get("message", "")}
    if st.get("state") == "fitted":
        out["r2"] = (st.get("fit") or {}).get("r2")
        out["accepted"] = pages.accept_probe() if pages else c.post("/api/probes/calibration/accept").status_code
    else:
        out["recovery"] = _recover(c)
    return out


def _estop(c: httpx.Client, body: dict[str, Any], pages: _Pages | None, data: Path) -> dict[str, Any]:
    """One recording e-stopped 2 s after its motor started (the header's button when ``pages``): stop time,
    steps, outcome, refusal until re-arm."""
    status, answer = pages.record(body) if pages else _post(c, "/api/record", body)
    if status != 202:
        return {"refused": status, "detail": answer}
    run_id = answer["run_id"]
    started = _motor_started(c, data, run_id, 120)  # under load the pre-roll can start seconds after the request
    time.sleep(2.0)  # 2 s of waves
    t0 = time.perf_counter()
    e_status, e_answer = pages.estop() if pages else _post(c, "/api/estop", {})
    answered_ms = (time.perf_counter() - t0) * 1000
    run = _wait_run(c, 120)
    motor = _motor(data, run)
    again = c.post("/api/record", json=body)
    c.post("/api/devices/rearm")
    return {
        "status": e_status,
        "answered_ms": round(answered_ms, 1),
        "by": "page button" if pages else "API",
        "wavemaker_stopped_after_ms": e_answer.get("stopped_after_ms", {}).get("wavemaker"),
        "run": run_id,
        "state": run["state"],
        "reason": run["reason"],
        "executed_steps": motor.get("executed_steps"),
        "planned_steps": motor.get("planned"),
        "new_recording_while_stopped": again.status_code,
        "motor_started_after_request_s": started,
    }


def _motor_started(c: httpx.Client, data: Path, run_id: int, timeout_s: float) -> float | None:
    """Seconds until run ``run_id``'s journal has its ``motor_start`` (the board's START), None if not in time."""
    from tankside.sessions.archive.journal import Journal

    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        d = c.get(f"/api/runs/{run_id}").json().get("directory")
        path = data / d / rf.JOURNAL if d else None
        if path is not None and path.exists():
            if any(r.get("k") == "event" and r.get("name") == "motor_start" for r in Journal.read(path)):
                return round(time.monotonic() - t0, 2)
        time.sleep(0.1)
    return None


def main_json(s: SoakSettings) -> str:
    return json.dumps(run_soak(s), indent=1)
