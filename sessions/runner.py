"""One call that records a run end to end on the simulated rig: what ``tankside record`` and the Record page use.

:func:`record_sim_run` creates the run in the archive (``planned``), builds the simulated rig — the virtual
flume cameras (:mod:`.sim_rig`), the firmware simulator behind a pseudo-terminal driven by
:class:`tankside.drivers.wavemaker.Wavemaker`, simulated probes on the same surface — and runs the
:class:`~.recording.Recorder`.  The wave in the virtual flume follows the plan's frequency and amplitude and
starts after the pre-roll.  Errors before anything moves raise :class:`RecordingError` and leave no run behind
in ``recording`` state (the run is marked ``aborted`` with the reason).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..pipeline.errors import PipelineError
from ..pipeline.reconstruction import ReconstructionConfig
from .archive import Archive, RunRow
from .errors import RecordingError
from .recording import Recorder, RecordSettings
from .sim_rig import FlumeFrameSource, ProcessFrameSource, SimProbes, SimRigSpec


@dataclass
class SimRunRequest:
    session: str
    plan_path: Path | None
    settings: RecordSettings
    spec: SimRigSpec = field(default_factory=SimRigSpec)
    operator: str = ""
    camera_process: bool = False  # cameras in a child process (fault tests kill it)
    camera_drivers: bool = False  # record through tankside.drivers.cameras' simulated pair (periodic wave only)
    cycle_frames: int = 0  # replay N pre-rendered frames (storage benchmarks)
    prerender: bool | None = None  # cache still water + one wave period (None: above 640×480 px; see sim_rig)
    wavemaker: bool = True
    sim_speed: float = 1.0
    tags: list[str] = field(default_factory=list)
    stop: str = "duration"  # duration: settings.duration_s | reflection: the session's reflection-free time


def plan_waveform(plan: Any) -> tuple[str, dict[str, Any]]:
    h = plan.header
    params = h.get("parameters", "{}")
    try:
        params = json.loads(params) if isinstance(params, str) else dict(params)
    except ValueError:
        params = {}
    return str(h.get("waveform", "")), params


def record_sim_run(archive: Archive, req: SimRunRequest, run_id: int | None = None,
                   on_progress: Callable[[dict[str, Any]], None] | None = None,
                   on_surface: Callable[[Any], None] | None = None,
                   on_recorder: Callable[[Recorder], None] | None = None) -> RunRow:
    from ..drivers.errors import DriverError
    from ..drivers.serial_link import SerialLink
    from ..drivers.sim_board import SimOptions
    from ..drivers.wavemaker import Wavemaker, check_plan
    from ..pipeline.step_schedule import StepPlan
    from ..pipeline.wavemaker_rig import WavemakerRig

    if req.stop not in ("duration", "reflection"):
        raise RecordingError(f"stop {req.stop!r} must be duration or reflection")
    if req.stop == "duration":
        req.settings.check()
    plan, waveform = None, ""
    params: dict[str, Any] = {}
    wm_rig = WavemakerRig.from_toml(None)
    if req.plan_path is not None:
        try:
            plan = StepPlan.read_csv(req.plan_path)
            check_plan(plan, wm_rig)
        except (OSError, PipelineError) as exc:
            raise RecordingError(f"plan {req.plan_path}: {exc}") from None
        waveform, params = plan_waveform(plan)
    sess = archive.get_or_create_session(req.session, water_depth_mm=50.0)
    stop = None
    if req.stop == "reflection":
        from .reflection_stop import reflection_stop

        stop = reflection_stop(sess.rig_config or {}, sess.water_depth_mm, plan.header if plan else None,
                               req.settings.preroll_s)
        req.settings = replace(req.settings, duration_s=round(stop.duration_s, 4))
        req.settings.check()
    spec = req.spec
    if params.get("freq_hz"):
        spec = SimRigSpec(**{**spec.__dict__, "freq_hz": float(params["freq_hz"]),
                             "amplitude_mm": float(params.get("amp_mm", spec.amplitude_mm)),
                             "wave_start_s": req.settings.preroll_s})
    if spec.body:  # the float is released (or forced) when the pre-roll ends
        spec = replace(spec, wave_start_s=req.settings.preroll_s)
    body = spec.floating_body()
    if body is not None and (req.camera_drivers or req.settings.mode != "raw"):
        raise RecordingError(f"a simulated body ({spec.body}) is recorded in raw mode by the flume cameras "
                             f"(got mode {req.settings.mode}, camera drivers {req.camera_drivers})")
    plan_doc = {"path": str(req.plan_path) if req.plan_path else "", "header": plan.header if plan else {}}
    if run_id is None:
        run_id = archive.add_run(sess.id, plan=plan_doc, waveform=waveform, operator=req.operator,
                                 mode=req.settings.mode, fps=req.settings.fps, duration_s=req.settings.duration_s,
                                 tags=req.tags).id
    else:
        archive.update_run(run_id, plan=plan_doc, waveform=waveform, operator=req.operator)
    source: Any
    if req.camera_drivers:
        from .camera_source import sim_driver_source

        source = sim_driver_source(spec)
    else:
        source_cls = ProcessFrameSource if req.camera_process else FlumeFrameSource
        source = source_cls(spec, req.settings.fps, req.cycle_frames, req.prerender)
    link = wm = None
    try:
        if plan is not None and req.wavemaker:
            link = SerialLink("sim", watchdog_ms=wm_rig.watchdog_ms, sim=SimOptions(speed=req.sim_speed))
            try:
                link.open()
            except DriverError as exc:
                raise RecordingError(f"wavemaker board: {exc}") from None
            wm = Wavemaker(link, wm_rig)
            try:
                wm.check(plan)  # this board's own step-rate ceiling too, before anything is recorded
            except (DriverError, PipelineError) as exc:
                raise RecordingError(f"plan {req.plan_path}: {exc}") from None
        recon = ReconstructionConfig(rows=spec.rows, cols=spec.cols)
        source.apply_preset(sess.camera_presets or {})
        rec = Recorder(archive, run_id, source, source.rig, recon, req.settings, wavemaker=wm, plan=plan,
                       probes=SimProbes(spec.surface()), on_progress=on_progress, on_surface=on_surface,
                       finalize=body is None, live=body is None)
        if on_recorder is not None:
            on_recorder(rec)
        if link is not None and link.sim is not None:
            rec.journal_extra["board_pid"] = link.sim.pid
        if params.get("freq_hz"):
            rec.journal_extra["wave_freq_hz"] = float(params["freq_hz"])
        if body is not None:
            rec.journal_extra["body"] = body.describe()
        if stop is not None:
            rec.journal_extra["reflection_stop"] = stop.as_dict()
        if isinstance(source, ProcessFrameSource):
            rec.journal_extra["camera_pid"] = source.pid
        return rec.run()
    except RecordingError as exc:
        row = archive.get_run(run_id)
        if row.state in ("planned", "recording"):
            archive.update_run(run_id, state="aborted", reason=str(exc))
        raise
    finally:
        source.close()
        if link is not None:
            link.close()
