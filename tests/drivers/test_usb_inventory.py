"""USB inventory works here (no libusb backend, no permissions) and says why devices are missing."""

from __future__ import annotations

import json
from types import SimpleNamespace

import usb.core
from tankside.drivers import usb_inventory as ui


def test_inventory_never_crashes_and_is_json() -> None:
    inv = ui.inventory()
    back = json.loads(json.dumps(inv.as_dict()))
    assert set(back) == {"usb", "usb_available", "usb_note", "serial_ports"}
    if not inv.usb_available:
        assert inv.usb_note and inv.usb == []  # it says why, and lists nothing it could not see
        return
    # a backend: one entry per device libusb enumerates, each identified (vendor:product in hex, a kind)
    seen = sorted((f"{d.idVendor:04x}", f"{d.idProduct:04x}") for d in usb.core.find(find_all=True))
    assert sorted((e.vid, e.pid) for e in inv.usb) == seen
    assert inv.usb_note == "" and all(e.kind in ("rig-controller", "camera", "usb-serial", "other") for e in inv.usb)


def test_no_backend_is_reported(monkeypatch) -> None:
    def no_backend(**_kw):
        raise usb.core.NoBackendError("No backend available")

    monkeypatch.setattr(usb.core, "find", no_backend)
    inv = ui.inventory()
    assert not inv.usb_available and "libusb" in inv.usb_note


def test_known_devices_and_permission_errors(monkeypatch) -> None:
    class Dev(SimpleNamespace):
        def __iter__(self):
            return iter([[SimpleNamespace(bInterfaceClass=0xEF, bInterfaceSubClass=0x05)]] if self.vision else [])

        @property
        def manufacturer(self):
            raise usb.core.USBError("Access denied (insufficient permissions)")

    devs = [
        Dev(idVendor=0x2341, idProduct=0x805A, bus=1, address=4, vision=False),
        Dev(idVendor=0x2BA2, idProduct=0x4D55, bus=2, address=3, vision=True),
        Dev(idVendor=0x1234, idProduct=0x0001, bus=2, address=9, vision=False),
    ]
    monkeypatch.setattr(usb.core, "find", lambda **_kw: iter(devs))
    inv = ui.inventory()
    kinds = [(e.description, e.kind) for e in inv.usb]
    assert kinds[0] == ("Arduino Nano 33 BLE", "rig-controller")
    assert kinds[1][1] == "camera" and "USB3 Vision" in kinds[1][0]
    assert kinds[2] == ("unknown device", "other")
    assert all("permission" in e.note for e in inv.usb)
