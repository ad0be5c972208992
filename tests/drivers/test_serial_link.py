"""SerialLink against the firmware simulator over a real pty, and without any board."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from tankside.drivers import protocol as p
from tankside.drivers.errors import BoardNotFound, CommandRefused
from tankside.drivers.serial_link import SerialLink, find_port_by_usb
from tankside.drivers.sim_board import SimOptions

pytestmark = pytest.mark.usefixtures("simulator")


def test_hello_status_and_refusal() -> None:
    with SerialLink("sim") as link:
        assert link.info is not None and link.info.protocol == p.PROTOCOL_VERSION and link.info.queue_capacity == 4096
        st = link.status()
        assert not st.armed and st.mode == 0 and st.bad_frames == 0
        with pytest.raises(CommandRefused, match="NOT_ARMED"):
            link.request(p.Cmd.START)
        with pytest.raises(CommandRefused, match="BAD_VALUE"):
            link.set_config(p.ConfigKey.MAX_STEP_RATE_HZ, 0)


def test_bad_frames_never_move_anything() -> None:
    with SerialLink("sim") as link:
        link.request(p.Cmd.ARM)
        append = p.encode_frame(p.Cmd.APPEND, 77, p.pack_segments([(100, 1, 200)]))
        start = p.encode_frame(p.Cmd.START, 78)
        corrupt = bytearray(append)
        corrupt[6] ^= 0x08
        link.send_raw(bytes(corrupt))
        link.send_raw(append[:5] + b"\x00")  # truncated
        bad_start = bytearray(start)
        bad_start[-2] ^= 0x01
        link.send_raw(bytes(bad_start))
        time.sleep(0.3)
        st = link.status()
        assert st.bad_frames == 3
        assert st.executed_steps == 0 and st.position_steps == 0 and st.queued == 0 and st.mode == 0
        reports = []
        while not link.events.empty():
            ev = link.events.get()
            if ev.type == p.Evt.BAD_FRAME:
                reports.append(ev.payload[0])
        assert len(reports) == 3 and set(reports) <= {int(c) for c in p.FrameErrorCode}
        assert p.FrameErrorCode.CRC in reports  # the corrupted CRC byte of START


@pytest.mark.parametrize("cable", ["socket", "pty"])
def test_reconnect_keeps_the_board(cable: str) -> None:
    with SerialLink("sim", sim=SimOptions(cable=cable)) as link:
        assert link.info is not None and link.info.port.startswith("unix:") == (cable == "socket")
        link.request(p.Cmd.ARM)
        info = link.reconnect()
        assert info.protocol == p.PROTOCOL_VERSION
        assert link.status().armed  # same board, same state


def test_absent_board_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(BoardNotFound, match="no board at /dev/ttyDOESNOTEXIST"):
        SerialLink("/dev/ttyDOESNOTEXIST").open()
    with pytest.raises(BoardNotFound, match=f"no board at unix:{tmp_path}/none: cannot connect"):
        SerialLink(f"unix:{tmp_path}/none").open()
    with pytest.raises(BoardNotFound, match="simulator cable 'usb': use one of socket, pty"):
        SerialLink("sim", sim=SimOptions(cable="usb")).open()
    with pytest.raises(BoardNotFound, match="no serial port for USB device 2341:805a"):
        find_port_by_usb("2341:805a")
    with pytest.raises(BoardNotFound, match="VID:PID"):
        find_port_by_usb("arduino")


def test_watchdog_stops_motor_when_heartbeats_stop() -> None:
    with SerialLink("sim", sim=SimOptions(speed=1.0)) as link:
        link.set_config(p.ConfigKey.TRAVEL_MAX_STEPS, 1_000_000)
        link.request(p.Cmd.ARM)
        link.request(p.Cmd.APPEND, p.pack_segments([(60000, 1, 100)]))  # 6 s of motion
        link.start_heartbeat()
        link.request(p.Cmd.START)
        time.sleep(0.6)
        moving = link.status()
        assert moving.mode == 1 and moving.fault == p.Fault.NONE
        link.stop_heartbeat()
        ev = link.wait_event({p.Evt.FAULT}, timeout_s=3.0)
        assert ev.payload[0] == p.Fault.WATCHDOG
        a = link.status()
        time.sleep(0.3)
        b = link.status()
        assert a.mode == 0 and not a.armed and a.fault == p.Fault.WATCHDOG
        assert b.executed_steps == a.executed_steps < 60000  # nothing moves after the stop
        with pytest.raises(CommandRefused, match="NOT_ARMED"):
            link.request(p.Cmd.APPEND, p.pack_segments([(10, 1, 100)]))
