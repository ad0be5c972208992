"""List the cameras this host can reach: simulated ones, Aravis (GigE Vision / USB3 Vision) devices,
and USB3 Vision devices seen by pyusb that Aravis does not list — with why and what to do.

Aravis lists a USB3 Vision camera only when it can open it; a camera plugged in but owned by root (no
udev rule) is then invisible to it, yet pyusb (and sysfs) still see its vendor, model and serial.
:func:`usb_cameras_aravis_misses` turns those into entries whose ``note`` names the device node and the
udev rule that is missing (``/etc/udev/rules.d/80-tankside-cameras.rules``, see docs/cameras.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

UDEV_FILE = "/etc/udev/rules.d/80-tankside-cameras.rules"


@dataclass(frozen=True)
class CameraEntry:
    id: str
    backend: str  # "sim" | "aravis" | "usb"
    model: str
    serial: str
    vendor: str
    protocol: str
    note: str = ""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def usb_cameras_aravis_misses(
    aravis: Sequence[CameraEntry], usb: Sequence[Any], aravis_note: str = ""
) -> list[CameraEntry]:
    """USB cameras from the USB inventory (:class:`~tankside.drivers.usb_inventory.UsbEntry`, kind ``camera``)
    that Aravis does not list (matched by serial, else by vendor and model), each with a note saying why Aravis
    cannot open it: no permission on its node (the missing udev rule, spelled out), Aravis unavailable, or
    not a USB3 Vision device Aravis knows."""
    from ..usb_inventory import udev_rule

    listed = [e for e in aravis if e.protocol.lower().startswith("usb")]
    out: list[CameraEntry] = []
    for e in usb:
        if e.kind != "camera":
            continue
        serial = e.serial or ""
        if any((serial and a.serial == serial) or (not serial and a.model == (e.product or "")) for a in listed):
            continue
        vendor = e.manufacturer or e.description
        if aravis_note:
            why = f"Aravis cannot open it: {aravis_note}"
        elif e.writable is False:
            why = (
                f"Aravis cannot open it: no read-write permission on {e.node} — the udev rule is missing: "
                f"add `{udev_rule(e.vid)}` to {UDEV_FILE}, run `udevadm control --reload-rules && udevadm "
                "trigger`, add the station's user to plugdev and re-plug the camera"
            )
        elif e.node is None:
            why = (
                "Aravis does not list it and its device node is not visible here (inside a container, pass "
                "/dev/bus/usb through)"
            )
        else:
            why = (
                "Aravis does not list it although its node is writable: not a USB3 Vision device, or "
                "claimed by another program (a vendor viewer)"
            )
        out.append(
            CameraEntry(
                f"usb:{e.vid}:{e.pid}:{serial}",
                "usb",
                e.product or e.description,
                serial,
                vendor,
                "USB3Vision",
                "; ".join(n for n in (why, e.note) if n),
            )
        )
    return out


def list_cameras(include_sim: bool = True) -> tuple[list[CameraEntry], list[str]]:
    """(entries, notes): every camera found, and why a backend listed nothing (not installed, …)."""
    out: list[CameraEntry] = []
    notes: list[str] = []
    if include_sim:
        out += [
            CameraEntry(f"sim{i}", "sim", "Virtual flume camera", f"SIM{i:04d}", "Tankside", "sim") for i in range(2)
        ]
    from .aravis import aravis_available, aravis_devices

    ok, why = aravis_available()
    found: list[CameraEntry] = []
    if ok:
        found = aravis_devices()
        out += found
    else:
        notes.append(f"aravis: {why}")
    from ..usb_inventory import inventory

    inv = inventory()
    if not inv.usb_available:
        notes.append(f"usb: {inv.usb_note}")
    out += usb_cameras_aravis_misses(found, inv.usb, "" if ok else why)
    return out, notes
