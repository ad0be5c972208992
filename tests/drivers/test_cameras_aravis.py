"""Aravis backend against Aravis' own fake GigE Vision camera on loopback (``arv-fake-gv-camera-0.8 -i lo``).

Fails (not skips) under ``CI=true`` when Aravis or its fake camera is missing.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from collections.abc import Iterator

import pytest
from tankside.drivers.cameras.aravis import AravisCamera, aravis_available, aravis_devices
from tankside.drivers.errors import SettingOutOfBounds

FAKE = "arv-fake-gv-camera-0.8"


def require_aravis() -> None:
    ok, why = aravis_available()
    if not ok or shutil.which(FAKE) is None:
        msg = why or f"{FAKE} not installed (aravis-tools; run docker/system-deps.sh)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)


def fake_camera(loss_per_thousand: int = 0) -> Iterator[subprocess.Popen[bytes]]:
    require_aravis()
    args = [FAKE, "-i", "lo"] + (["-r", str(loss_per_thousand)] if loss_per_thousand else [])
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 10
    while not any(d.model == "Fake" for d in aravis_devices()):
        assert proc.poll() is None, f"{FAKE} exited with {proc.returncode}"
        assert time.monotonic() < end, f"{FAKE} not discovered on lo"
        time.sleep(0.2)
    yield proc
    proc.terminate()
    proc.wait(5)


@pytest.fixture()
def clean_camera() -> Iterator[AravisCamera]:
    for _ in fake_camera(0):
        cam = AravisCamera("gv0", "GV01")  # by serial: other GigE cameras (the virtual-flume ones) may be on lo
        yield cam
        cam.close()


@pytest.fixture()
def lossy_camera() -> Iterator[AravisCamera]:
    for _ in fake_camera(5):
        cam = AravisCamera("gv0", "GV01")  # by serial: other GigE cameras (the virtual-flume ones) may be on lo
        yield cam
        cam.close()


def grab_for(cam: AravisCamera, seconds: float) -> list:
    cam.start()
    out = []
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end:
            f = cam.grab(0.5)
            if f is not None:
                out.append(f)
    finally:
        cam.stop_acquisition()
    return out


def test_describe_bounds_and_readback(clean_camera: AravisCamera) -> None:
    info = clean_camera.describe()
    assert info.model == "Fake" and info.serial == "GV01" and "Mono8" in info.pixel_formats
    assert info.bounds["exposure_us"].maximum > info.bounds["exposure_us"].minimum > 0
    s = clean_camera.configure(exposure_us=2500, gain_db=3, frame_rate_hz=40)
    assert (s.exposure_us, s.gain_db, s.frame_rate_hz) == (2500, 3, 40)


def test_out_of_bounds_is_refused_and_the_camera_keeps_its_value(clean_camera: AravisCamera) -> None:
    clean_camera.configure(exposure_us=3000, gain_db=2)
    g_max = clean_camera.describe().bounds["gain_db"].maximum
    with pytest.raises(SettingOutOfBounds, match=f"gain_db 99 dB exceeds the maximum {g_max:g} dB"):
        clean_camera.configure(exposure_us=4000, gain_db=99)
    s = clean_camera.settings()  # read back from the device
    assert s.exposure_us == 3000 and s.gain_db == 2


def test_clean_stream_delivers_every_frame(clean_camera: AravisCamera) -> None:
    clean_camera.configure(frame_rate_hz=30, exposure_us=1000)
    frames = grab_for(clean_camera, 1.5)
    st = clean_camera.statistics()
    assert len(frames) >= 25 and st.incomplete == 0 and st.dropped == 0
    ids = [f.frame_id for f in frames]
    assert ids == list(range(ids[0], ids[0] + len(ids)))
    assert frames[0].image.shape == (512, 512)


def test_software_trigger_gives_one_frame_per_trigger(clean_camera: AravisCamera) -> None:
    clean_camera.configure(trigger_mode="on", trigger_source="Software")
    assert clean_camera.settings().trigger_mode == "on"
    clean_camera.start()
    try:
        assert clean_camera.grab(0.5) is None  # nothing without a trigger
        got = []
        for _ in range(3):
            clean_camera.trigger_software()
            got.append(clean_camera.grab(2.0))
    finally:
        clean_camera.stop_acquisition()
    assert all(f is not None for f in got)


def test_lost_packets_are_counted_incomplete_never_delivered(lossy_camera: AravisCamera) -> None:
    lossy_camera.configure(frame_rate_hz=40, exposure_us=1000)
    frames = grab_for(lossy_camera, 2.0)
    st = lossy_camera.statistics()
    assert st.incomplete > 0, "5 lost packets per thousand must show as incomplete frames"
    assert st.delivered == len(frames) and st.delivered > 0
    # every frame id the camera sent is accounted for exactly once: good, incomplete or dropped
    ids = sorted(f.frame_id for f in frames)
    assert len(set(ids)) == len(ids)
    assert st.delivered + st.incomplete + st.dropped >= ids[-1] - ids[0] + 1


def test_cli_grab_from_the_fake_camera(tmp_path, clean_camera: AravisCamera) -> None:  # type: ignore[no-untyped-def]
    import json

    from tankside.server.cli import build_app
    from typer.testing import CliRunner

    clean_camera.close()  # the CLI opens its own connection
    r = CliRunner().invoke(
        build_app(),
        [
            "cameras",
            "grab",
            "--backend",
            "aravis",
            "--frames",
            "5",
            "--exposure-us",
            "1500",
            "--gain",
            "4",
            "--fps",
            "30",
            "--out",
            str(tmp_path),
            "--json",
        ],
    )
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["frames_delivered"] >= 5 and d["exposure_us"] == 1500 and d["gain"] == 4
    assert len(list(tmp_path.glob("*.png"))) == 5
