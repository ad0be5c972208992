"""Virtual-flume GigE Vision cameras (``drivers/gige_sim``) through the real Aravis library on loopback.

Everything between camera and host is Aravis' own code: discovery, GVCP register access, GVSP streaming and
its lost packets.  The board's trigger comes from the real firmware simulator over the trigger cable
(``rig_sim --trigger-out``).  Fails (not skips) under ``CI=true`` when Aravis, its headers or a C compiler are
missing.  Frames are 320×240 (a bank renders in about a second).
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from tankside.drivers.cameras.aravis import AravisCamera, aravis_available, aravis_devices
from tankside.drivers.cameras.base import GrabbedFrame
from tankside.drivers.cameras.gige_sim import GigeSimConfig, GigeSimulator, device_id, write_bank
from tankside.drivers.cameras.trigger import start_board_train
from tankside.drivers.cameras.triggered import TriggeredPair
from tankside.drivers.serial_link import SerialLink
from tankside.drivers.sim_board import SimOptions


def require_gige_sim() -> None:
    ok, why = aravis_available()
    missing = [] if ok else [why]
    if not os.path.exists("/usr/include/aravis-0.8/arvgvfakecamera.h"):
        missing.append("libaravis-dev (Aravis headers) not installed")
    if shutil.which("cc") is None or shutil.which("pkg-config") is None:
        missing.append("cc / pkg-config not installed")
    if missing:
        msg = "; ".join(missing) + " (docker/system-deps.sh installs them)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)


@pytest.fixture(scope="module")
def bank(tmp_path_factory: pytest.TempPathFactory) -> Path:
    require_gige_sim()
    from tankside.sessions.recording.sim_rig import SimRigSpec

    spec = SimRigSpec()  # 320×240, 9×14 dots, 2 Hz / 1.5 mm after 0.5 s
    path = tmp_path_factory.mktemp("gige") / "flume.bank"
    write_bank(path, spec.renderer(), spec.freq_hz, spec.wave_start_s, phases=8)
    return path


def _serials(tag: str) -> tuple[str, str]:
    k = f"{os.getpid() % 100000:05d}"
    return (f"T{tag}{k}A", f"T{tag}{k}B")


@pytest.fixture()
def pair_sim(bank: Path) -> Iterator[GigeSimulator]:
    sim = GigeSimulator(bank, GigeSimConfig(_serials("P")))
    try:
        sim.wait_discoverable()
        assert sim.wait_cache(30)
        yield sim
    finally:
        sim.close()


def test_each_camera_is_discoverable_on_its_own_address_and_opens_by_serial(pair_sim: GigeSimulator) -> None:
    a, b = pair_sim.config.serials
    addresses = [c["address"] for c in pair_sim.ready["cameras"]]
    assert len(set(addresses)) == 2 and all(ad.startswith("127.") for ad in addresses)
    listed = {e.serial: e for e in aravis_devices()}
    assert listed[a].id == device_id(a) and listed[a].vendor == "Tankside"
    cams = [AravisCamera("cam0", a), AravisCamera("cam1", b)]  # by serial, as in a rig file
    try:
        infos = [c.describe() for c in cams]
        assert [i.serial for i in infos] == [a, b]  # each open reached its own camera
        assert all(i.sensor_size == (320, 240) for i in infos)
        s = cams[0].configure(exposure_us=3000, gain_db=6, frame_rate_hz=40)
        assert (s.exposure_us, s.gain_db, s.frame_rate_hz) == (3000, 6, 40)
        assert cams[1].settings().exposure_us == 6000  # the other camera untouched
    finally:
        for c in cams:
            c.close()


def _grab(cam: AravisCamera, n: int, timeout_s: float = 5.0) -> list[GrabbedFrame]:
    out: list[GrabbedFrame] = []
    cam.start()
    end = time.monotonic() + timeout_s
    try:
        while len(out) < n and time.monotonic() < end:
            f = cam.grab(0.5)
            if f is not None:
                out.append(f)
    finally:
        cam.stop_acquisition()
    return out


def test_images_are_the_flume_and_follow_exposure_gain_and_roi(pair_sim: GigeSimulator) -> None:
    cam = AravisCamera("cam0", pair_sim.config.serials[0])
    try:
        cam.configure(frame_rate_hz=50, exposure_us=6000, gain_db=10)
        ref = _grab(cam, 3)[-1].image
        assert ref.shape == (240, 320) and ref.dtype == np.uint8
        assert ref.max() > 120 > 40 > np.median(ref)  # bright dots on a dark background
        cam.configure(exposure_us=3000)
        half = _grab(cam, 3)[-1].image
        ratio = (half.astype(float).mean() - 2.0) / (ref.astype(float).mean() - 2.0)  # 2 DN black level
        assert ratio == pytest.approx(0.5, abs=0.05)
        cam.configure(exposure_us=6000, gain_db=4)  # -6 dB: half the signal again
        assert (_grab(cam, 3)[-1].image.astype(float).mean() - 2.0) / (ref.mean() - 2.0) == pytest.approx(0.5, abs=0.06)
        cam.configure(gain_db=10, roi=(64, 32, 128, 96))
        crop = _grab(cam, 3)[-1].image
        assert crop.shape == (96, 128)
        r = np.corrcoef(crop.ravel().astype(float), ref[32:128, 64:192].ravel().astype(float))[0, 1]
        assert r > 0.8  # the same part of the scene (noise differs)
    finally:
        cam.close()


@pytest.fixture()
def link(pair_sim: GigeSimulator) -> Iterator[SerialLink]:
    from tankside.drivers.sim_board import ensure_simulator_built

    ensure_simulator_built()
    lk = SerialLink("sim", watchdog_ms=0, sim=SimOptions(trigger_out=(pair_sim.trigger_in,)))
    lk.open()
    yield lk
    lk.close()


def _triggered(sim: GigeSimulator, link: SerialLink, n: int, fps: float) -> tuple[TriggeredPair, list]:
    cams = [AravisCamera(f"cam{i}", s) for i, s in enumerate(sim.config.serials)]
    for c in cams:
        c.configure(trigger_mode="on", trigger_source="Software")
    pair = TriggeredPair(cams)
    pair.start()
    time.sleep(0.2)  # both acquiring before the first pulse
    assert start_board_train(link, fps, max_pulses=n) == pytest.approx(fps, rel=1e-3)
    outs = [pair.get(k, timeout_s=3.0) for k in range(1, n + 1)]
    return pair, outs


def test_board_pulses_give_one_frame_each_with_frame_ids_following_pulses(
    pair_sim: GigeSimulator, link: SerialLink
) -> None:
    n = 24
    pair, outs = _triggered(pair_sim, link, n, 40.0)
    try:
        assert all(o.frames is not None for o in outs)
        for k, o in enumerate(outs, start=1):
            a, b = o.frames  # type: ignore[misc]
            assert a.trigger_count == b.trigger_count == a.frame_id == k
            assert a.timestamp_s == b.timestamp_s  # the pulse's board time, one clock
        board_dt = np.diff([o.frames[0].timestamp_s for o in outs])  # type: ignore[index]
        assert board_dt == pytest.approx(1 / 40.0, abs=1e-4)
        st = pair.stats()
        assert all(v["delivered"] == n and v["incomplete"] == v["dropped"] == 0 for v in st.values())
        time.sleep(0.3)
        sent = {c["serial"]: c for c in pair_sim.stats()}
        assert all(c["frames_sent"] >= n and c["triggers_missed"] == 0 for c in sent.values())
    finally:
        pair.stop()


def test_the_last_triggers_lost_frame_is_a_lost_pair_not_a_stopped_camera(
    pair_sim: GigeSimulator, link: SerialLink
) -> None:
    """No newer frame can follow the run's last trigger: a frame missing there is counted lost (the run keeps what
    it recorded), where a missing frame before the end means the camera stopped.  Trigger 5 never fires here."""
    from tankside.drivers.cameras.triggered import CameraStopped

    pair, outs = _triggered(pair_sim, link, 4, 40.0)
    try:
        assert all(o.frames is not None for o in outs)
        with pytest.raises(CameraStopped, match="delivered no frame for trigger 5"):
            pair.get(5, timeout_s=0.5)
        end = pair.get(5, timeout_s=0.5, last=True)
        assert end.frames is None and end.missing == {"cam0": "dropped", "cam1": "dropped"}, end
        assert all(v["pairs_lost"] == {"incomplete": 0, "dropped": 1} for v in pair.stats().values()), pair.stats()
    finally:
        pair.stop()


def test_lost_packets_are_counted_and_never_passed_on_as_frames(bank: Path) -> None:
    n, fps = 40, 40.0
    got: dict[float, dict[int, bytes]] = {}
    for ratio in (0.0, 0.01):
        sim = GigeSimulator(bank, GigeSimConfig(_serials("L"), lost_ratio=ratio))
        try:
            sim.wait_discoverable()
            assert sim.wait_cache(30)
            lk = SerialLink("sim", watchdog_ms=0, sim=SimOptions(trigger_out=(sim.trigger_in,)))
            lk.open()
            try:
                pair, outs = _triggered(sim, lk, n, fps)
                try:
                    stats = pair.stats()
                finally:
                    pair.stop()
            finally:
                lk.close()
        finally:
            sim.close()
        got[ratio] = {o.count: o.frames[0].image.tobytes() for o in outs if o.frames is not None}
        lost = [o for o in outs if o.frames is None]
        if ratio == 0.0:
            assert not lost
            continue
        # ~57 packets a frame at 1 % loss: about 40 % of frames incomplete in each camera
        assert all(v["incomplete"] > 0 for v in stats.values())
        for name, v in stats.items():  # every trigger is accounted for, once
            assert v["delivered"] + v["incomplete"] + v["dropped"] == n, (name, v)
            assert sum(v["pairs_lost"].values()) == sum(1 for o in lost if name in o.missing)
        assert all(set(o.missing.values()) <= {"incomplete", "dropped"} for o in lost)
    # a good frame under loss is the lossless frame of the same trigger, byte for byte
    assert got[0.01] and all(got[0.01][k] == got[0.0][k] for k in got[0.01])
