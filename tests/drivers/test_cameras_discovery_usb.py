"""USB3 Vision cameras Aravis cannot open: listed with vendor/model/serial and the missing udev rule."""

from __future__ import annotations

from tankside.drivers import usb_inventory as ui


def _usb_camera(**kw: object) -> ui.UsbEntry:
    base = dict(
        vid="2ba2",
        pid="4d55",
        description="USB3 Vision camera (Daheng Imaging camera)",
        kind="camera",
        bus=2,
        address=3,
        manufacturer="Daheng Imaging",
        product="MER2-301-125U3M",
        serial="FCS21110123",
    )
    base.update(kw)
    return ui.UsbEntry(**base)  # type: ignore[arg-type]


def test_a_usb3_vision_camera_aravis_cannot_open_names_the_missing_udev_rule() -> None:
    from tankside.drivers.cameras.discovery import CameraEntry, usb_cameras_aravis_misses

    owned_by_root = _usb_camera(node="/dev/bus/usb/002/003", writable=False)
    out = usb_cameras_aravis_misses([], [owned_by_root])
    assert len(out) == 1
    e = out[0]
    assert (e.backend, e.vendor, e.model, e.serial, e.protocol) == (
        "usb",
        "Daheng Imaging",
        "MER2-301-125U3M",
        "FCS21110123",
        "USB3Vision",
    )
    assert "/dev/bus/usb/002/003" in e.note and 'ATTR{idVendor}=="2ba2"' in e.note and "udev" in e.note
    listed = CameraEntry(
        "Daheng Imaging-MER2-301-125U3M-FCS21110123",
        "aravis",
        "MER2-301-125U3M",
        "FCS21110123",
        "Daheng Imaging",
        "USB3Vision",
    )
    assert usb_cameras_aravis_misses([listed], [owned_by_root]) == []  # Aravis has it: listed once
    other = _usb_camera(kind="usb-serial")
    assert usb_cameras_aravis_misses([], [other]) == []
    no_aravis = usb_cameras_aravis_misses([], [owned_by_root], aravis_note="Aravis GObject bindings unavailable")
    assert "Aravis cannot open it: Aravis GObject bindings unavailable" in no_aravis[0].note


def test_strings_come_from_sysfs_when_the_device_cannot_be_opened(tmp_path) -> None:
    d = tmp_path / "2-1"
    d.mkdir()
    for k, v in {
        "busnum": "2",
        "devnum": "3",
        "manufacturer": "Daheng Imaging",
        "product": "MER2-301-125U3M",
        "serial": "FCS21110123",
    }.items():
        (d / k).write_text(v + "\n")
    (tmp_path / "usb2").mkdir()  # a hub without the files: skipped
    assert ui.sysfs_strings(2, 3, root=tmp_path) == {
        "manufacturer": "Daheng Imaging",
        "product": "MER2-301-125U3M",
        "serial": "FCS21110123",
    }
    assert ui.sysfs_strings(2, 4, root=tmp_path) == {}
    node_dir = tmp_path / "dev" / "002"
    node_dir.mkdir(parents=True)
    (node_dir / "003").write_bytes(b"")
    node, writable = ui.device_node(2, 3, root=tmp_path / "dev")
    assert node == str(node_dir / "003") and writable is True
    assert ui.device_node(2, 9, root=tmp_path / "dev") == (None, None)
