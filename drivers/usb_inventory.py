"""What is plugged in: USB devices (pyusb) and serial ports (pyserial), matched to known rig parts.

Works without a libusb backend or without permission to open devices: the inventory then says so in
``usb_note`` and still lists the serial ports, which need neither.  A device whose string descriptors cannot
be read (no permission to open it) gets manufacturer, product and serial from sysfs
(``/sys/bus/usb/devices/*/``, readable by everyone), and ``node`` / ``writable`` say whether this user may
open its ``/dev/bus/usb/BBB/DDD`` node (what Aravis needs for a USB3 Vision camera).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

#: (vendor id, product id or None for any) -> what it is, kind.
KNOWN: dict[tuple[int, int | None], tuple[str, str]] = {
    (0x2341, 0x805A): ("Arduino Nano 33 BLE", "rig-controller"),
    (0x2341, 0x005A): ("Arduino Nano 33 BLE (bootloader)", "rig-controller"),
    (0x2341, None): ("Arduino board", "rig-controller"),
    (0x2A03, None): ("Arduino board (arduino.org)", "rig-controller"),
    (0x1A86, 0x7523): ("CH340 USB-serial adapter", "usb-serial"),
    (0x0403, None): ("FTDI USB-serial adapter", "usb-serial"),
    (0x10C4, 0xEA60): ("CP210x USB-serial adapter", "usb-serial"),
    (0x2BA2, None): ("Daheng Imaging camera", "camera"),
    (0x2676, None): ("Basler camera", "camera"),
    (0x1E10, None): ("FLIR (Point Grey) camera", "camera"),
    (0x1AB2, None): ("Allied Vision camera", "camera"),
    (0x1409, None): ("IDS Imaging camera", "camera"),
    (0x199E, None): ("The Imaging Source camera", "camera"),
}
SYSFS_USB = Path("/sys/bus/usb/devices")
DEV_USB = Path("/dev/bus/usb")
USB3_VISION = (0xEF, 0x05)  # interface class / subclass of USB3 Vision devices


def identify(vid: int, pid: int) -> tuple[str, str] | None:
    """(description, kind) of a known device, or None."""
    return KNOWN.get((vid, pid)) or KNOWN.get((vid, None))


@dataclass
class UsbEntry:
    vid: str
    pid: str
    description: str
    kind: str
    bus: int | None = None
    address: int | None = None
    manufacturer: str | None = None
    product: str | None = None
    serial: str | None = None
    note: str = ""
    node: str | None = None  # /dev/bus/usb/BBB/DDD
    writable: bool | None = None  # may this user open it (None: node not found)


@dataclass
class Inventory:
    usb: list[UsbEntry] = field(default_factory=list)
    usb_available: bool = True
    usb_note: str = ""
    serial_ports: list[dict[str, Any]] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _usb_entries(inv: Inventory) -> None:
    try:
        import usb.core
    except ImportError:
        inv.usb_available, inv.usb_note = False, "pyusb is not installed"
        return
    try:
        devices = list(usb.core.find(find_all=True))
    except usb.core.NoBackendError:
        inv.usb_available = False
        inv.usb_note = "no libusb backend found (install libusb-1.0); USB devices not listed"
        return
    except (usb.core.USBError, OSError) as exc:
        inv.usb_available, inv.usb_note = False, f"USB enumeration failed: {exc}"
        return
    for dev in devices:
        vid, pid = int(dev.idVendor), int(dev.idProduct)
        known = identify(vid, pid)
        desc, kind = known if known else ("unknown device", "other")
        entry = UsbEntry(
            f"{vid:04x}", f"{pid:04x}", desc, kind, getattr(dev, "bus", None), getattr(dev, "address", None)
        )
        try:
            for cfg in dev:
                for intf in cfg:
                    if (intf.bInterfaceClass, intf.bInterfaceSubClass) == USB3_VISION:
                        entry.kind, entry.description = "camera", f"USB3 Vision camera ({desc})"
        except (usb.core.USBError, ValueError, NotImplementedError):
            pass
        try:
            entry.manufacturer, entry.product = dev.manufacturer, dev.product
            entry.serial = dev.serial_number
        except (usb.core.USBError, ValueError, NotImplementedError) as exc:
            entry.note = f"strings unreadable (no permission to open the device?): {exc}"
            strings = sysfs_strings(entry.bus, entry.address)
            entry.manufacturer = strings.get("manufacturer") or entry.manufacturer
            entry.product = strings.get("product") or entry.product
            entry.serial = strings.get("serial") or entry.serial
        entry.node, entry.writable = device_node(entry.bus, entry.address)
        inv.usb.append(entry)


def sysfs_strings(bus: int | None, address: int | None, root: Path = SYSFS_USB) -> dict[str, str]:
    """manufacturer / product / serial of USB device ``bus``:``address`` as the kernel read them (sysfs), {} if
    not found; needs no permission on the device."""
    if bus is None or address is None or not root.is_dir():
        return {}
    for d in root.iterdir():
        try:
            if int((d / "busnum").read_text()) != bus or int((d / "devnum").read_text()) != address:
                continue
        except (OSError, ValueError):
            continue
        out: dict[str, str] = {}
        for key in ("manufacturer", "product", "serial"):
            try:
                out[key] = (d / key).read_text().strip()
            except OSError:
                pass
        return out
    return {}


def device_node(bus: int | None, address: int | None, root: Path = DEV_USB) -> tuple[str | None, bool | None]:
    """(path of the usbfs node, whether this user may open it read-write) for ``bus``:``address``."""
    if bus is None or address is None:
        return None, None
    node = root / f"{bus:03d}" / f"{address:03d}"
    if not node.exists():
        return None, None
    return str(node), os.access(node, os.R_OK | os.W_OK)


def udev_rule(vid: str) -> str:
    """The udev rule that lets members of ``plugdev`` open USB devices of vendor ``vid`` (4 hex digits)."""
    return f'SUBSYSTEM=="usb", ATTR{{idVendor}}=="{vid.lower()}", MODE="0660", GROUP="plugdev"'


def _serial_ports(inv: Inventory) -> None:
    import serial.tools.list_ports

    for info in serial.tools.list_ports.comports():
        row: dict[str, Any] = {"device": info.device, "description": info.description}
        if info.vid is not None and info.pid is not None:
            row["vid"], row["pid"] = f"{info.vid:04x}", f"{info.pid:04x}"
            known = identify(info.vid, info.pid)
            if known:
                row["identified"], row["kind"] = known
            row["serial"] = info.serial_number
        inv.serial_ports.append(row)


def inventory() -> Inventory:
    """Everything the host can see, without raising for missing backends or permissions."""
    inv = Inventory()
    _usb_entries(inv)
    _serial_ports(inv)
    return inv
