"""A pyserial-like port over one end of a stream socketpair (the simulated serial link).

The simulated serial firmware (``python -m sim_backend.firmware.process --socket-fd N``)
serves the protocol's byte stream (COBS + CRC-16 frames) on the other end. Why not a
pseudo-terminal: the bytes written into a pty reach its reader through a kernel worker
of an *unbound* work queue, which the scheduler wakes on an idle CPU; on a VM whose idle
vCPUs take milliseconds to wake that hand-over stalled 5–12 ms several times a run, past
the host's 3-cycle encoder staleness limit (docs/figures/realtime.md). Pinning
those workers means writing the system-wide ``/sys/devices/virtual/workqueue/cpumask``,
which a simulation must not do. A socketpair wakes the reader directly, on the writer's
CPU. What it does not model of a UART: baud-rate pacing, line noise (injected instead,
by :class:`firmware_bridge.faults.FaultySerial`), termios settings.
"""

from __future__ import annotations

import array
import fcntl
import select
import socket
import termios

import serial


class SocketPort:
    """The host's end of the socketpair with the interface of
    :class:`firmware_bridge.links.PortLike` (``timeout`` 0 = non-blocking reads).

    Reading the peer's end of file (the firmware process died) raises
    :class:`serial.SerialException`, as pyserial does for a hung-up device, so the link
    reports the firmware lost.
    """

    def __init__(self, sock: socket.socket, write_timeout_s: float = 0.1) -> None:
        self.sock = sock
        sock.setblocking(False)
        self.timeout: float | None = 0
        self.write_timeout_s = write_timeout_s
        self._buf = array.array("i", [0])

    @property
    def in_waiting(self) -> int:
        """Bytes ready to read now."""
        fcntl.ioctl(self.sock.fileno(), termios.FIONREAD, self._buf, True)
        return int(self._buf[0])

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes; waits up to ``timeout`` s for the first (0: not at all)."""
        if self.timeout:
            ready, _, _ = select.select([self.sock], [], [], self.timeout)
            if not ready:
                return b""
        try:
            data = self.sock.recv(max(size, 1))
        except BlockingIOError:
            return b""
        except OSError as exc:
            raise serial.SerialException(f"simulated serial link: {exc}") from exc
        if not data:
            raise serial.SerialException("simulated serial link: the firmware process is gone")
        return data

    def write(self, data: bytes) -> int:
        """Write all of ``data`` (waiting up to the write timeout for room)."""
        view = memoryview(data)
        while view:
            try:
                n = self.sock.send(view)
            except BlockingIOError:
                _, ready, _ = select.select([], [self.sock], [], self.write_timeout_s)
                if not ready:
                    raise serial.SerialTimeoutException("simulated serial link: write timeout") from None
                continue
            except OSError as exc:
                raise serial.SerialException(f"simulated serial link: {exc}") from exc
            view = view[n:]
        return len(data)

    def close(self) -> None:
        self.sock.close()
