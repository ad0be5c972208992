"""drivers/streaming.py's flow control against the PC simulator (the real firmware core on a socket): every START,
on a tick or not, comes with the board's queue as full as the plan allows, and the APPENDs that follow keep pace
with the motion.  Field bug: a START from the Wavemaker page (no tick) came after half a second of motion, then
APPENDs back to back filled the queue while the plan played its fastest part (on the Mega 2560, steps 3-5 ms late;
tests/firmware/test_streamed_plans.py plays this flow control on the Mega image)."""

from __future__ import annotations

from typing import Any

from tankside.drivers import protocol as p
from tankside.drivers.serial_link import SerialLink
from tankside.drivers.sim_board import SimOptions
from tankside.drivers.streaming import PRELOAD_S, segment_ends_us, stream_segments
from tankside.pipeline.wavemaker import step_schedule as ss
from tankside.pipeline.wavemaker import waveforms as wf
from tankside.pipeline.wavemaker.rig import WavemakerRig


class Recorder:
    """The link as stream_segments uses it, with every command it sends noted in order (START included)."""

    def __init__(self, link: SerialLink) -> None:
        self.link = link
        self.sent: list[int] = []

    def request(self, cmd: int, payload: bytes = b"", **kw: Any) -> bytes:
        self.sent.append(cmd)
        return self.link.request(cmd, payload, **kw)

    def status(self) -> p.Status:
        self.sent.append(p.Cmd.STATUS)
        return self.link.status()


def _play(plan: ss.StepPlan, speed: float) -> tuple[Any, Recorder, SerialLink]:
    link = SerialLink("sim", sim=SimOptions(speed=speed))
    link.open()
    link.request(p.Cmd.ARM)
    link.start_heartbeat()
    rec = Recorder(link)
    assert link.info is not None
    rep = stream_segments(rec, plan.segments(), link.info.queue_capacity)
    ev = link.wait_event({p.Evt.RUN_DONE, p.Evt.FAULT}, timeout_s=plan.duration_us / 1e6 / speed + 30)
    assert ev.type == p.Evt.RUN_DONE, ev
    return rep, rec, link


def test_an_untimed_start_comes_with_the_whole_plan_queued_when_it_fits() -> None:
    plan = ss.plan(wf.regular(2.0, 3.0, 8), WavemakerRig())  # 4 s, 0.5 s was the former preload
    rep, rec, link = _play(plan, speed=4.0)
    try:
        assert rep.queued_at_start_s * 1e6 == segment_ends_us(plan.segments())[-1] > 4 * PRELOAD_S * 1e6
        start = rec.sent.index(p.Cmd.START)
        assert p.Cmd.APPEND not in rec.sent[start:]  # nothing left to send once it moves
        assert rec.sent[start - 1] == p.Cmd.END  # the whole plan, END included, before START
    finally:
        link.close()


def test_an_untimed_start_of_a_longer_plan_comes_with_the_queue_full_and_appends_keep_pace() -> None:
    """The rig's fastest plan for 22 s (about 4 400 segments) on the simulator's 4 096-segment queue, at 4x speed:
    START once the queue is full (the old code: 0.5 s queued, then APPENDs back to back until it was), the rest in
    APPENDs during the run as STATUS shows room, and every step played."""
    plan = ss.plan(wf.regular(6.0, 2.65, 130), WavemakerRig())
    segs = plan.segments()
    rep, rec, link = _play(plan, speed=4.0)
    try:
        assert link.info is not None
        cap = link.info.queue_capacity
        assert len(segs) > cap
        ends = segment_ends_us(segs)
        assert rep.queued_at_start_s * 1e6 >= ends[cap - p.SEGMENTS_PER_APPEND - 1], rep
        start = rec.sent.index(p.Cmd.START)
        assert rec.sent[:start].count(p.Cmd.APPEND) >= (cap - p.SEGMENTS_PER_APPEND) // p.SEGMENTS_PER_APPEND
        after = rec.sent[start + 1 :]
        assert after.count(p.Cmd.APPEND) == rep.appends - rec.sent[:start].count(p.Cmd.APPEND) > 0
        assert after.index(p.Cmd.STATUS) < after.index(p.Cmd.APPEND)  # room seen before the first one
        assert link.status().executed_steps == plan.total_steps
    finally:
        link.close()
