"""One call that records a run end to end: what ``tankside record`` and the Record page use.

:func:`record_run` creates the run in the archive (``planned``) and runs the :class:`~.sequence.Recorder` on
the devices it is handed (:class:`RunDevices`: the rig's wavemaker — the station's own, so its e-stop reaches
it — a camera source, an interlock that says when the rig is e-stopped).  ``sessions/`` builds no device:
the station (``server/routes/record.py``) and the CLI (``tankside record --config``) hand theirs in.  Without a
camera source the virtual flume's cameras (:mod:`.sim_rig`) record; probes are simulated on the same surface.
The water in the virtual flume follows the plan (:func:`.sim_rig.plan_surface`: its frequency, amplitude,
ramps and duration, from the end of the pre-roll; still water when the run has no plan).
Anything that stops a run before it starts raises :class:`RecordingError` and leaves the run ``aborted``
with the reason, never ``planned`` or ``recording``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from tankside.pipeline.errors import PipelineError
from tankside.pipeline.stereo.reconstruction import ReconstructionConfig
from tankside.sessions.archive.index import Archive, RunRow, utcnow
from tankside.sessions.errors import RecordingError
from tankside.sessions.reconstruct.reprocess import process_run_dir
from tankside.sessions.recording.sequence import Recorder, RecordSettings
from tankside.sessions.recording.sim_rig import (
    FlumeFrameSource,
    ProcessFrameSource,
    SimProbes,
    SimRigSpec,
    plan_surface,
)


@dataclass
class RunDevices:
    """The rig's devices a recording drives (handed in; see module docstring).

    ``wavemaker``: ``check(plan)``, ``run(plan)``, ``stop()`` (:class:`tankside.drivers.wavemaker.Wavemaker`);
    ``cameras``: ``spec -> frame source`` (``arm``/``frame``/``settings``/``apply_preset``/``close``/``rig``),
    ``None`` for the virtual flume's cameras; ``interlock``: why nothing may move now (``""``: armed);
    ``board_pid``: the firmware simulator's pid (fault tests), when there is one; ``release``: called once the
    recording no longer needs the devices (acquisition and motion over, cameras closed), before its products are
    made, so the board can take another job (Home after a fault) meanwhile; ``products``: how the run's products
    are made once it ends (``run_dir, recon -> {name: file}``; the station's makes them in a child process,
    ``server/products_process.py``), ``None`` for :func:`~tankside.sessions.reconstruct.reprocess.process_run_dir`
    in this process."""

    wavemaker: Any = None
    cameras: Callable[[SimRigSpec], Any] | None = None
    interlock: Callable[[], str] = field(default=lambda: "")
    board_pid: int | None = None
    release: Callable[[], None] = field(default=lambda: None)
    # the run's probe source for its simulated water and data dir (start/read/stop: the board's stream,
    # sessions/recording/board_probes.py); None: the host-side simulated probes (SimProbes)
    probes: Callable[[Any, Path], Any] | None = None
    products: Callable[[Path, ReconstructionConfig], dict[str, str]] | None = None


@dataclass
class SimRunRequest:
    session: str
    plan_path: Path | None
    settings: RecordSettings
    spec: SimRigSpec = field(default_factory=SimRigSpec)
    operator: str = ""
    camera_process: bool = False  # cameras in a child process (fault tests kill it)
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


def _products_after(run_dir: Path, recon: ReconstructionConfig) -> dict[str, str]:
    """The recorded run's products (surface, probes, analysis), made as soon as it ends."""
    return process_run_dir(run_dir, recon, force=True)


def record_run(
    archive: Archive,
    req: SimRunRequest,
    devices: RunDevices | None = None,
    run_id: int | None = None,
    on_progress: Callable[[dict[str, Any]], None] | None = None,
    on_surface: Callable[[Any], None] | None = None,
    on_recorder: Callable[[Recorder], None] | None = None,
    on_ended: Callable[[RunRow], None] | None = None,
) -> RunRow:
    """Record ``req`` on ``devices`` (see module docstring); a run given by ``run_id`` is used, else one is added.
    ``on_ended(row)`` is called once the run's end is written, before its products are made (the return)."""
    dev = devices or RunDevices()
    ids = [run_id] if run_id is not None else []
    try:
        return _record(archive, req, dev, ids, on_progress, on_surface, on_recorder, on_ended)
    except BaseException as exc:
        if ids:
            row = archive.get_run(ids[-1])
            if row.state in ("planned", "recording"):
                archive.update_run(ids[-1], state="aborted", ended=utcnow(), reason=str(exc) or type(exc).__name__)
        raise


def _record(
    archive: Archive,
    req: SimRunRequest,
    dev: RunDevices,
    ids: list[int],
    on_progress: Callable[[dict[str, Any]], None] | None,
    on_surface: Callable[[Any], None] | None,
    on_recorder: Callable[[Recorder], None] | None,
    on_ended: Callable[[RunRow], None] | None = None,
) -> RunRow:
    from tankside.pipeline.wavemaker.plan_limits import check_plan
    from tankside.pipeline.wavemaker.rig import WavemakerRig
    from tankside.pipeline.wavemaker.step_schedule import StepPlan

    if req.stop not in ("duration", "reflection"):
        raise RecordingError(f"stop {req.stop!r} must be duration or reflection")
    if req.stop == "duration":
        req.settings.check()
    plan, waveform = None, ""
    params: dict[str, Any] = {}
    wm = dev.wavemaker if req.wavemaker else None
    if req.plan_path is not None:
        try:
            plan = StepPlan.read_csv(req.plan_path)
            if wm is None:
                check_plan(plan, WavemakerRig.from_toml(None))
        except (OSError, PipelineError) as exc:
            raise RecordingError(f"plan {req.plan_path}: {exc}") from None
        waveform, params = plan_waveform(plan)
        if req.wavemaker and wm is None:
            raise RecordingError(f"plan {req.plan_path}: a wave run needs the rig's wavemaker, and none was given")
    sess = archive.get_or_create_session(req.session, water_depth_mm=50.0)
    stop = None
    if req.stop == "reflection":
        from tankside.sessions.recording.reflection_stop import reflection_stop

        stop = reflection_stop(
            sess.rig_config or {}, sess.water_depth_mm, plan.header if plan else None, req.settings.preroll_s
        )
        req.settings = replace(req.settings, duration_s=round(stop.duration_s, 4))
        req.settings.check()
    spec = req.spec
    if params.get("freq_hz"):
        spec = SimRigSpec(
            **{
                **spec.__dict__,
                "freq_hz": float(params["freq_hz"]),
                "amplitude_mm": float(params.get("amp_mm", spec.amplitude_mm)),
                "wave_start_s": req.settings.preroll_s,
            }
        )
    if spec.body:  # the float is released (or forced) when the pre-roll ends
        spec = replace(spec, wave_start_s=req.settings.preroll_s)
    elif spec.wave is None:  # the water follows the plan (its ramps and duration); still water without one
        spec = replace(
            spec,
            wave=plan_surface(
                plan.header if plan is not None else None, req.settings.preroll_s, sess.water_depth_mm or 50.0
            ),
        )
    body = spec.floating_body()
    if body is not None and (dev.cameras is not None or req.settings.mode != "raw"):
        raise RecordingError(
            f"a simulated body ({spec.body}) is recorded in raw mode by the flume cameras "
            f"(got mode {req.settings.mode}, camera drivers {dev.cameras is not None})"
        )
    plan_doc = {"path": str(req.plan_path) if req.plan_path else "", "header": plan.header if plan else {}}
    if not ids:
        ids.append(
            archive.add_run(
                sess.id,
                plan=plan_doc,
                waveform=waveform,
                operator=req.operator,
                mode=req.settings.mode,
                fps=req.settings.fps,
                duration_s=req.settings.duration_s,
                tags=req.tags,
            ).id
        )
    else:
        archive.update_run(ids[0], plan=plan_doc, waveform=waveform, operator=req.operator)
    run_id = ids[-1]
    if plan is not None and wm is not None:
        why = dev.interlock()
        if why:
            raise RecordingError(f"{why}: nothing moves until the devices are re-armed")
        try:
            wm.check(plan)  # this board's own step-rate ceiling too, before anything is recorded
            wm.prepare(plan)  # its segments now, not at the end of the pre-roll
        except Exception as exc:  # PlanLimitError or the board's refusal, named
            raise RecordingError(f"plan {req.plan_path}: {exc}") from None
    source: Any
    if dev.cameras is not None:
        source = dev.cameras(spec)
    else:
        source_cls = ProcessFrameSource if req.camera_process else FlumeFrameSource
        source = source_cls(spec, req.settings.fps, req.cycle_frames, req.prerender)
    closed: list[bool] = []

    def close_source() -> None:
        if not closed:
            closed.append(True)
            source.close()

    def acquired() -> None:  # the cameras (and a board's trigger) are done with: the board is free
        close_source()
        dev.release()

    try:
        recon = ReconstructionConfig(rows=spec.rows, cols=spec.cols)
        source.apply_preset(sess.camera_presets or {})
        probes = SimProbes(spec.surface()) if dev.probes is None else dev.probes(spec.surface(), archive.data_dir)
        if callable(getattr(probes, "follow_trigger", None)) and callable(getattr(source, "trigger_one_board_s", None)):
            probes.follow_trigger(source)  # board-triggered cameras: the probes on the frames' clock (board_probes.py)
        rec = Recorder(
            archive,
            run_id,
            source,
            source.rig,
            recon,
            req.settings,
            wavemaker=wm if plan else None,
            plan=plan,
            probes=probes,
            on_progress=on_progress,
            on_surface=on_surface,
            finalize=(dev.products or _products_after) if body is None else None,
            live=body is None,
            interlock=dev.interlock,
            on_acquired=acquired,
            on_ended=on_ended,
        )
        if on_recorder is not None:
            on_recorder(rec)
        if dev.board_pid is not None and plan is not None and wm is not None:
            rec.journal_extra["board_pid"] = dev.board_pid
        if params.get("freq_hz"):
            rec.journal_extra["wave_freq_hz"] = float(params["freq_hz"])
        if body is not None:
            rec.journal_extra["body"] = body.describe()
        elif spec.wave is not None:
            rec.journal_extra["sim_water"] = spec.wave.describe()
        if stop is not None:
            rec.journal_extra["reflection_stop"] = stop.as_dict()
        if isinstance(source, ProcessFrameSource):
            rec.journal_extra["camera_pid"] = source.pid
        return rec.run()
    finally:
        close_source()
