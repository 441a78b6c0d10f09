"""The system seam of the doctor: every read of this machine it makes.

:class:`SystemFacts` reads files, runs ``ip``, reads resource limits, opens the cameras
and the calibration file, and asks the bus-load models; tests substitute a fake, so each
check runs passing and failing without root, hardware or a real-time kernel.
"""

from __future__ import annotations

import glob
import os
import platform
import resource
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class CommandResult:
    """Exit status and output of a command the doctor ran."""

    returncode: int
    stdout: str
    stderr: str


@dataclass(frozen=True)
class CameraProbe:
    """What a camera reported after being asked for a size and a rate.

    Attributes:
        opened: the device opened and delivered one frame.
        width, height: size of the frame actually delivered, px (0 when not opened).
        fps: frame rate the driver reports after the request, Hz (0 when unknown).
        error: why it did not open, "" when it did.
    """

    opened: bool
    width: int = 0
    height: int = 0
    fps: float = 0.0
    error: str = ""


@dataclass(frozen=True)
class CalibrationInfo:
    """Image sizes found in a stereo calibration file, (width, height) px each.

    Attributes:
        sizes: key in the file -> (width, height), e.g. ``{"image_size": (1280, 720)}``.
        looked_for: the keys that were tried, for the report.
    """

    sizes: dict[str, tuple[int, int]]
    looked_for: tuple[str, ...]


#: Keys of the calibration file that may hold the image size, in the order tried.
CALIBRATION_SIZE_KEYS = (
    "image_size",
    "left/image_size",
    "right/image_size",
    "left_image_size",
    "right_image_size",
    "image_width/image_height",
)


class SystemFacts:
    """Every read of the system the doctor makes; tests substitute a fake.

    Methods return ``None`` (or an empty value) where the thing is absent rather than
    raising, so that the checks see absence as a finding.
    """

    def read_file(self, path: str) -> str | None:
        """Text of ``path`` (stripped), or None when it does not exist or cannot be read."""
        try:
            return Path(path).read_text(encoding="utf-8", errors="replace").strip()
        except OSError:
            return None

    def exists(self, path: str) -> bool:
        """True when ``path`` exists (symlinks followed)."""
        return os.path.exists(path)

    def realpath(self, path: str) -> str:
        """``path`` with every symlink resolved (udev names point at /dev/ttyUSBn)."""
        return os.path.realpath(path)

    def access_rw(self, path: str) -> bool:
        """True when this process may open ``path`` for reading and writing."""
        return os.access(path, os.R_OK | os.W_OK)

    def glob(self, pattern: str) -> list[str]:
        """Sorted paths matching ``pattern``."""
        return sorted(glob.glob(pattern))

    def run_command(self, argv: Sequence[str]) -> CommandResult | None:
        """Run ``argv`` (5 s limit); None when the program is not installed."""
        if shutil.which(argv[0]) is None:
            return None
        try:
            proc = subprocess.run(
                list(argv), capture_output=True, text=True, timeout=5.0, check=False
            )
        except (OSError, subprocess.TimeoutExpired) as exc:
            return CommandResult(returncode=-1, stdout="", stderr=str(exc))
        return CommandResult(proc.returncode, proc.stdout, proc.stderr)

    def getrlimit(self, name: str) -> tuple[int, int]:
        """(soft, hard) of ``resource.RLIMIT_<name>``; ``resource.RLIM_INFINITY`` is -1."""
        return resource.getrlimit(getattr(resource, f"RLIMIT_{name}"))

    def geteuid(self) -> int:
        """Effective user id (0: root, which bypasses the RT and memlock limits)."""
        return os.geteuid()

    def kernel_version(self) -> str:
        """``uname -v``: the kernel's build string, which names PREEMPT_RT / PREEMPT_DYNAMIC."""
        return platform.uname().version

    def open_camera(self, device: str, width: int, height: int, fps: float) -> CameraProbe:
        """Open ``device`` with OpenCV, ask for ``width``×``height`` at ``fps``, grab a frame."""
        import cv2

        cap = cv2.VideoCapture(device, cv2.CAP_V4L2)
        try:
            if not cap.isOpened():
                return CameraProbe(opened=False, error="cv2.VideoCapture could not open it")
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
            cap.set(cv2.CAP_PROP_FPS, fps)
            ok, frame = cap.read()
            if not ok or frame is None:
                return CameraProbe(opened=False, error="opened, but delivered no frame")
            return CameraProbe(
                opened=True,
                width=int(frame.shape[1]),
                height=int(frame.shape[0]),
                fps=float(cap.get(cv2.CAP_PROP_FPS)),
            )
        finally:
            cap.release()

    def load_calibration(self, path: str) -> CalibrationInfo:
        """Image sizes stored in an OpenCV FileStorage calibration file.

        Raises:
            ValueError: the file cannot be parsed by cv2.FileStorage.
        """
        import cv2

        try:
            fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
        except (cv2.error, SystemError) as exc:  # OpenCV 5 raises SystemError on non-YAML
            raise ValueError(f"cv2.FileStorage cannot parse {path}: {exc}") from exc
        try:
            if not fs.isOpened():
                raise ValueError(f"cv2.FileStorage cannot open {path}")
            sizes: dict[str, tuple[int, int]] = {}
            for key in CALIBRATION_SIZE_KEYS:
                if key == "image_width/image_height":
                    w, h = fs.getNode("image_width"), fs.getNode("image_height")
                    if not w.empty() and not h.empty():
                        sizes[key] = (int(w.real()), int(h.real()))
                    continue
                head, _, tail = key.partition("/")
                node = fs.getNode(head)
                if tail:
                    if not node.isMap():
                        continue
                    node = node.getNode(tail)
                size = _node_size(node)
                if size is not None:
                    sizes[key] = size
            return CalibrationInfo(sizes=sizes, looked_for=CALIBRATION_SIZE_KEYS)
        finally:
            fs.release()

    def message_set_load(self, rate_hz: float, n_drives: int, bitrate: int) -> Any:
        """The CAN bus load of the message set (``firmware_bridge.busload``).

        Raises:
            ImportError: the bus-load model is not installed.
        """
        from firmware_bridge.busload import message_set_load

        return message_set_load(rate_hz=rate_hz, n_drives=n_drives, bitrate=bitrate)

    def cia402_probe(self, source: str) -> list[tuple[bool, int, str]]:
        """Probe the CiA 402 drives of the configuration file ``source`` on its CAN bus
        (:meth:`hal.backends.cia402.Cia402Bus.probe`): (ok, node id, text) per drive."""
        import can

        from hal.backends.cia402 import Cia402Bus
        from hal.cia402_config import parse_cia402
        from hal.config import load_config as load_hw
        from hal.config import parse_config as parse_hw

        hw = load_hw(source) if source and os.path.isfile(source) else parse_hw({})
        ccfg = parse_cia402(hw.cia402, hw.n_drives)
        bus = Cia402Bus(lambda: can.Bus(interface=hw.can_interface, channel=hw.can_channel,
                                        bitrate=hw.can_bitrate, **hw.can_options), hw, ccfg)
        return bus.probe()

    def odrive_config(self, source: str) -> tuple[Any, Any]:
        """(hardware configuration, ``hardware.odrive`` section) of the file ``source``."""
        from hal.config import load_config as load_hw
        from hal.config import parse_config as parse_hw
        from hal.odrive_config import parse_odrive

        hw = load_hw(source) if source and os.path.isfile(source) else parse_hw({})
        return hw, parse_odrive(hw.odrive, hw.n_drives)

    def odrive_probe(self, source: str) -> list[tuple[bool, int, str]]:
        """Probe the ODrives of the configuration file ``source`` on its CAN bus
        (:meth:`hal.backends.odrive.OdriveBus.probe`): (ok, node id, text) per axis."""
        import can

        from hal.backends.odrive import OdriveBus

        hw, ocfg = self.odrive_config(source)
        bus = OdriveBus(lambda: can.Bus(interface=hw.can_interface, channel=hw.can_channel,
                                        bitrate=hw.can_bitrate), hw, ocfg)
        return bus.probe()

    def serial_link_load(self, rate_hz: float, n_drives: int, baudrate: int) -> Any:
        """The serial line load of the message set (``firmware_bridge.busload.serial_load``).

        Returns an object with ``to_firmware``, ``from_firmware`` and ``worst`` fractions.

        Raises:
            ImportError: the bus-load model is not installed.
        """
        from firmware_bridge.busload import serial_load

        return serial_load(rate_hz=rate_hz, n_drives=n_drives, baudrate=baudrate)


def _node_size(node: Any) -> tuple[int, int] | None:
    """(width, height) from a FileStorage node holding a 2-sequence or a 1×2 / 2×1 matrix."""
    if node is None or node.empty():
        return None
    if node.isSeq() and node.size() == 2:
        return int(node.at(0).real()), int(node.at(1).real())
    mat = node.mat()
    if mat is not None and mat.size == 2:
        flat = mat.reshape(-1)
        return int(flat[0]), int(flat[1])
    return None
