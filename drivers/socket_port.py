"""A serial cable as a Unix stream socket: the part of pyserial's ``Serial`` that :class:`~.serial_link.SerialLink`
uses (``read``, ``in_waiting``, ``write``, ``close``, ``port``), for a board served on a socket.

The firmware simulator listens on one (``rig_sim --socket PATH``) because a pty puts a kernel worker thread at
normal priority between the two ends (see ``firmware/sim/rig_sim.cpp``): under load, bytes written on time
reached the simulator up to 269 ms later and its watchdog fired.  A socket wakes the reader directly, as a
real board's USB serial port has no such stage.  A port spelled ``unix:PATH`` opens one (``--port unix:PATH``).
"""

from __future__ import annotations

import array
import fcntl
import select
import socket
import termios
import time

import serial

UNIX_PREFIX = "unix:"


class UnixSocketPort:
    """A connected Unix stream socket with ``timeout_s`` for reads and ``write_timeout_s`` for writes, as
    ``serial.Serial(path, timeout=..., write_timeout=...)``; one thread may read while another writes."""

    def __init__(self, path: str, timeout_s: float, write_timeout_s: float) -> None:
        self.port = UNIX_PREFIX + path
        self.timeout_s, self.write_timeout_s = timeout_s, write_timeout_s
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            sock.connect(path)
        except OSError as exc:
            sock.close()
            raise serial.SerialException(f"cannot connect to {path}: {exc}") from None
        sock.setblocking(False)
        self._sock: socket.socket | None = sock

    def _open(self) -> socket.socket:
        if self._sock is None:
            raise serial.PortNotOpenError()
        return self._sock

    @property
    def in_waiting(self) -> int:
        """Bytes that can be read now."""
        buf = array.array("i", [0])
        fcntl.ioctl(self._open().fileno(), termios.FIONREAD, buf)
        return int(buf[0])

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes: what has arrived, waiting up to the read timeout for the first; ``b""`` if none.
        Raises ``serial.SerialException`` when the board's end closed."""
        sock = self._open()
        try:
            ready, _, _ = select.select([sock], [], [], self.timeout_s)
            if not ready:
                return b""
            data = sock.recv(size)
        except BlockingIOError:
            return b""
        except (OSError, ValueError) as exc:  # closed under the reader
            raise serial.SerialException(f"{self.port}: {exc}") from None
        if not data:
            raise serial.SerialException(f"{self.port}: the board's end closed the connection")
        return data

    def write(self, data: bytes) -> int:
        """All of ``data``; ``serial.SerialTimeoutException`` past the write timeout."""
        sock = self._open()
        view = memoryview(data)
        deadline = time.monotonic() + self.write_timeout_s
        while view:
            try:
                sent = sock.send(view)
            except BlockingIOError:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise serial.SerialTimeoutException(
                        f"{self.port}: write timed out after {self.write_timeout_s:g} s"
                    ) from None
                select.select([], [sock], [], left)
                continue
            view = view[sent:]
        return len(data)

    def close(self) -> None:
        if self._sock is not None:
            try:
                self._sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            self._sock.close()
            self._sock = None


def open_port(path: str, baudrate: int, timeout_s: float, write_timeout_s: float) -> serial.Serial | UnixSocketPort:
    """``unix:PATH``: a board on a Unix socket; anything else: a serial device through pyserial."""
    if path.startswith(UNIX_PREFIX):
        return UnixSocketPort(path[len(UNIX_PREFIX) :], timeout_s, write_timeout_s)
    return serial.Serial(path, baudrate, timeout=timeout_s, write_timeout=write_timeout_s)
