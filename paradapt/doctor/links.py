"""``paradapt doctor``: check that this machine can drive the robot, and say what to fix.

Every check reads the system only through one :class:`SystemFacts` object (files, the
``ip`` command, resource limits, the cameras, the calibration file, the bus-load model),
so tests replace that object and exercise each check passing and failing without root,
hardware or a real-time kernel.

Each check returns one or more :class:`Finding` lines: ``PASS``, ``WARN`` (works, but
worse than it should be), ``FAIL`` (fix before a run; the line says how) or ``SKIP``
(not used by the configured backend). :func:`run_checks` never raises: an unexpected
exception inside a check becomes a ``FAIL`` line that names it.

The doctor reads the ``hardware`` section of the lab configuration (see
``deploy/kamal-lab.yaml``) and the drive count from ``robot.drives``; every other
top-level section is ignored.
"""

from __future__ import annotations

import glob
import json
import os
import platform
import resource
import shutil
import subprocess
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from paradapt.cli import ConfigError

PASS = "PASS"
WARN = "WARN"
FAIL = "FAIL"
SKIP = "SKIP"

#: SCHED_FIFO priority the loop is expected to ask for; the limits file grants 95.
REQUIRED_RTPRIO = 80
#: Worst-case (full bit stuffing) load the message set may put on the CAN bus or the
#: serial line, as a fraction: the rest of each cycle is the margin for retransmitted
#: frames and jitter. Same budget as ``firmware_bridge.busload.MAX_LOAD`` and the
#: can-setup script: 3 drives at 1 kHz fit 1 Mbit/s (69 % worst case), not 500 kbit/s.
MAX_BUS_LOAD = 0.7
#: FTDI latency timer wanted, ms (the adapter's default, 16 ms, delays every reply).
WANT_LATENCY_TIMER_MS = 1
#: A camera must deliver at least this fraction of the configured frame rate.
FPS_TOLERANCE = 0.95
BACKENDS = ("sim", "can", "serial", "cia402", "odrive")


# --------------------------------------------------------------------------------------
# configuration


@dataclass(frozen=True)
class CanConfig:
    """``hardware.can``: python-can interface name, channel and bitrate (bit/s)."""

    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int = 1_000_000


@dataclass(frozen=True)
class SerialConfig:
    """``hardware.serial``: the drives' serial port and its baud rate (bit/s)."""

    port: str = "/dev/paradapt-drives"
    baudrate: int = 1_000_000


@dataclass(frozen=True)
class CameraConfig:
    """``hardware.cameras``: the two stereo cameras' devices, image size (px) and rate (Hz)."""

    left: str = "/dev/paradapt-cam-left"
    right: str = "/dev/paradapt-cam-right"
    width: int = 1280
    height: int = 720
    fps: float = 100.0


@dataclass(frozen=True)
class DoctorConfig:
    """The keys of the lab configuration the doctor checks against.

    Attributes:
        backend: ``hardware.backend``, one of :data:`BACKENDS`.
        rate_hz: ``hardware.rate_hz``, control-loop rate, Hz.
        can, serial, cameras: the matching ``hardware`` sub-sections.
        calibration: ``hardware.calibration``, path of the stereo calibration
            (OpenCV FileStorage YAML written by ``paradapt calibrate``).
        n_drives: number of entries in ``robot.drives`` (3 for Kamal-ol-molk).
        source: where the configuration came from (file path or "built-in defaults").
    """

    backend: str = "can"
    rate_hz: float = 1000.0
    can: CanConfig = field(default_factory=CanConfig)
    serial: SerialConfig = field(default_factory=SerialConfig)
    cameras: CameraConfig = field(default_factory=CameraConfig)
    calibration: str = "/etc/paradapt/stereo.yaml"
    n_drives: int = 3
    source: str = "built-in defaults"


def _given(data: Mapping[str, Any], *keys: str) -> Any:
    """The value at ``data[k0][k1]...`` of an already validated mapping, or None."""
    node: Any = data
    for k in keys:
        if not isinstance(node, Mapping) or node.get(k) is None:
            return None
        node = node[k]
    return node


def _doctor_view(data: Mapping[str, Any], hw: Any, source: str) -> DoctorConfig:
    """The doctor's view of a configuration validated by :mod:`hal.config`: the values it
    gave, and for keys the file leaves out the lab template's (``deploy/kamal-lab.yaml``)."""
    d = DoctorConfig()

    def pick(default: Any, *keys: str) -> Any:
        value = _given(data, *keys)
        return default if value is None else value

    cams = hw.cameras
    return DoctorConfig(
        backend=hw.backend,
        rate_hz=float(hw.rate_hz),
        can=CanConfig(interface=pick(d.can.interface, "hardware", "can", "interface"),
                      channel=pick(d.can.channel, "hardware", "can", "channel"),
                      bitrate=int(hw.can_bitrate)),
        serial=SerialConfig(port=pick(d.serial.port, "hardware", "serial", "port"),
                            baudrate=int(hw.serial_baudrate)),
        cameras=CameraConfig(left=cams.get("left", d.cameras.left),
                             right=cams.get("right", d.cameras.right),
                             width=int(cams.get("width", d.cameras.width)),
                             height=int(cams.get("height", d.cameras.height)),
                             fps=float(cams.get("fps", d.cameras.fps))),
        calibration=cams.get("calibration", d.calibration),
        n_drives=hw.n_drives,
        source=source,
    )


def _check_message_set(hw: Any) -> None:
    """Refuse, as ``paradapt run`` does, a message set its own transport cannot carry."""
    if hw.backend in ("can", "serial"):
        hw.check_transport(hw.backend)


def parse_config(data: Mapping[str, Any] | None, source: str = "built-in defaults") -> DoctorConfig:
    """Build a :class:`DoctorConfig` from a parsed YAML document.

    The mapping is validated by :func:`hal.config.parse_config`, the loader ``paradapt
    run`` uses, so that the two accept and refuse the same configurations; keys it
    leaves out take the defaults of ``deploy/kamal-lab.yaml``.

    Raises:
        ConfigError: a key is unknown, has the wrong type or is out of range (the message
            names the key, the value and the allowed range).
    """
    from hal.config import HardwareConfigError
    from hal.config import parse_config as parse_hardware

    try:
        hw = parse_hardware(data, source)
        _check_message_set(hw)
    except HardwareConfigError as exc:
        raise ConfigError(str(exc)) from None
    return _doctor_view(data or {}, hw, source)


def load_config(path: str | os.PathLike[str] | None) -> DoctorConfig:
    """Read the lab configuration file; ``None`` gives the built-in defaults.

    The file goes through :func:`hal.config.load_config_data`, the one loader of
    ``paradapt run --config`` and ``home --config``.

    Raises:
        ConfigError: the file is missing, unreadable, not UTF-8 YAML, incomplete, or has
            a bad value.
    """
    if path is None:
        return DoctorConfig()
    from hal.config import HardwareConfigError, load_config_data

    try:
        data, hw = load_config_data(os.fspath(path))
        _check_message_set(hw)
    except HardwareConfigError as exc:
        raise ConfigError(str(exc)) from None
    return _doctor_view(data, hw, str(path))


# --------------------------------------------------------------------------------------
# the system seam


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


# --------------------------------------------------------------------------------------
# checks


@dataclass(frozen=True)
class Finding:
    """One line of the doctor's report.

    Attributes:
        status: PASS, WARN, FAIL or SKIP.
        check: short name of the check, e.g. ``rt-priority``.
        finding: what was found (with the values read).
        fix: for WARN/FAIL, what to do about it.
    """

    status: str
    check: str
    finding: str
    fix: str = ""

    def line(self) -> str:
        """The report line: ``STATUS check: finding[ -> fix: ...]``."""
        text = f"{self.status:<4} {self.check}: {self.finding}"
        if self.fix and self.status in (FAIL, WARN):
            text += f" -> fix: {self.fix}"
        return text


Check = Callable[[DoctorConfig, SystemFacts], list[Finding]]
RLIM_INFINITY = resource.RLIM_INFINITY


def check_rt_priority(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """SCHED_FIFO at the loop's priority is permitted (RLIMIT_RTPRIO, or root)."""
    name = "rt-priority"
    if facts.geteuid() == 0:
        return [_root_capability(facts, name, CAP_SYS_NICE, "CAP_SYS_NICE", "SCHED_FIFO")]
    soft, hard = facts.getrlimit("RTPRIO")
    fix = (
        "install deploy/limits.d/99-paradapt-rt.conf in /etc/security/limits.d/ and log in "
        "again (or run under deploy/systemd/paradapt@.service, which sets LimitRTPRIO=95)"
    )
    if soft == RLIM_INFINITY or soft >= REQUIRED_RTPRIO:
        return [Finding(PASS, name, f"RLIMIT_RTPRIO {_rlim(soft)} >= {REQUIRED_RTPRIO}")]
    if soft > 0:
        return [
            Finding(
                WARN,
                name,
                f"RLIMIT_RTPRIO {soft} allows SCHED_FIFO only below the loop's "
                f"priority {REQUIRED_RTPRIO}",
                fix,
            )
        ]
    return [
        Finding(
            FAIL,
            name,
            f"RLIMIT_RTPRIO soft {soft} (hard {_rlim(hard)}): SCHED_FIFO not permitted, "
            "the 1 kHz loop would run at normal priority",
            fix,
        )
    ]


def check_memlock(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """mlockall of the whole process is permitted (RLIMIT_MEMLOCK unlimited, or root)."""
    name = "memlock"
    if facts.geteuid() == 0:
        return [_root_capability(facts, name, CAP_IPC_LOCK, "CAP_IPC_LOCK", "mlockall")]
    soft, _hard = facts.getrlimit("MEMLOCK")
    if soft == RLIM_INFINITY:
        return [Finding(PASS, name, "RLIMIT_MEMLOCK unlimited")]
    return [
        Finding(
            FAIL,
            name,
            f"RLIMIT_MEMLOCK {soft // 1024} KiB: mlockall of a Python process with numpy "
            "and OpenCV (hundreds of MiB) fails, page faults can stall the loop",
            "install deploy/limits.d/99-paradapt-rt.conf (memlock unlimited) or run under "
            "the service (LimitMEMLOCK=infinity)",
        )
    ]


CAP_IPC_LOCK = 14
CAP_SYS_NICE = 23


def _root_capability(facts: SystemFacts, name: str, bit: int, cap: str, what: str) -> Finding:
    """Root bypasses the limits only with the capability (a container may drop it)."""
    status = facts.read_file("/proc/self/status") or ""
    for line in status.splitlines():
        if line.startswith("CapEff:"):
            if int(line.split()[1], 16) >> bit & 1:
                return Finding(PASS, name, f"running as root with {cap}: {what} not limited")
            return Finding(
                FAIL,
                name,
                f"running as root but without {cap} (a container?): {what} refused",
                f"grant {cap} (docker: --cap-add {cap.removeprefix('CAP_')}) or run on the host",
            )
    return Finding(PASS, name, f"running as root: {what} not limited")


def check_preemption(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """The kernel preempts fully (PREEMPT_RT best; PREEMPT or PREEMPT_DYNAMIC in full mode)."""
    name = "kernel-preemption"
    rt_fix = "install a PREEMPT_RT kernel (Debian/Ubuntu: linux-image-rt-amd64 / linux-realtime)"
    if facts.read_file("/sys/kernel/realtime") == "1":
        return [Finding(PASS, name, "PREEMPT_RT (/sys/kernel/realtime = 1)")]
    version = facts.kernel_version()
    if "PREEMPT_RT" in version:
        return [Finding(PASS, name, f"PREEMPT_RT (uname -v: {version})")]
    if "PREEMPT_DYNAMIC" in version:
        mode = _preempt_mode(facts)
        if mode is None:
            return [
                Finding(
                    WARN,
                    name,
                    "PREEMPT_DYNAMIC, mode unknown (/sys/kernel/debug/sched/preempt "
                    "unreadable, no preempt= on the kernel command line)",
                    f"mount debugfs to read the mode, boot with preempt=full, or {rt_fix}",
                )
            ]
        if mode == "full":
            return [
                Finding(
                    WARN,
                    name,
                    "PREEMPT_DYNAMIC in full mode: usable at 1 kHz, but not PREEMPT_RT",
                    rt_fix,
                )
            ]
        return [
            Finding(
                FAIL,
                name,
                f"PREEMPT_DYNAMIC in {mode} mode: kernel sections run unpreempted for "
                "milliseconds",
                f"boot with preempt=full (add it to GRUB_CMDLINE_LINUX) or {rt_fix}",
            )
        ]
    if "PREEMPT" in version.split():
        return [Finding(WARN, name, "PREEMPT (full preemption), not PREEMPT_RT", rt_fix)]
    return [
        Finding(
            FAIL,
            name,
            f"no kernel preemption (uname -v: {version}): latencies of milliseconds",
            rt_fix,
        )
    ]


def _preempt_mode(facts: SystemFacts) -> str | None:
    """Selected PREEMPT_DYNAMIC mode from debugfs ("none voluntary (full)") or the cmdline."""
    text = facts.read_file("/sys/kernel/debug/sched/preempt")
    if text:
        for word in text.split():
            if word.startswith("(") and word.endswith(")"):
                return word[1:-1]
    cmdline = facts.read_file("/proc/cmdline") or ""
    for word in cmdline.split():
        if word.startswith("preempt="):
            return word.split("=", 1)[1]
    return None


def check_governor(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """Every CPU runs the ``performance`` frequency governor (no wake-up ramp)."""
    name = "cpu-governor"
    paths = facts.glob("/sys/devices/system/cpu/cpu*/cpufreq/scaling_governor")
    if not paths:
        return [
            Finding(
                WARN,
                name,
                "no cpufreq interface (virtual machine, or scaling off in firmware)",
                "check the BIOS power profile is 'maximum performance' on the lab PC",
            )
        ]
    governors = {p.split("/")[5]: facts.read_file(p) or "?" for p in paths}
    slow = {cpu: g for cpu, g in governors.items() if g != "performance"}
    if not slow:
        return [Finding(PASS, name, f"performance on all {len(governors)} CPUs")]
    listed = ", ".join(f"{cpu}={g}" for cpu, g in sorted(slow.items()))
    return [
        Finding(
            FAIL,
            name,
            f"{listed}: frequency ramps add latency after each idle period",
            "sudo cpupower frequency-set -g performance (or echo performance | sudo tee "
            "/sys/devices/system/cpu/cpu*/cpufreq/scaling_governor)",
        )
    ]


def check_can(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """The CAN interface is present, up, at the configured bitrate and not bus-off."""
    name = "can-interface"
    if cfg.backend not in ("can", "cia402", "odrive"):
        return [Finding(SKIP, name, f"not used (hardware.backend = {cfg.backend})")]
    ch = cfg.can.channel
    setup = f"sudo deploy/can-setup.sh {ch} {cfg.can.bitrate}"
    if cfg.can.interface != "socketcan":
        return [
            Finding(
                WARN,
                name,
                f"interface {cfg.can.interface!r} is not SocketCAN: the doctor cannot check it",
                "check the adapter with its vendor tool",
            )
        ]
    if not facts.exists(f"/sys/class/net/{ch}"):
        return [
            Finding(
                FAIL,
                name,
                f"{ch} not present (/sys/class/net/{ch} missing)",
                "plug in the CAN adapter and check `dmesg` for its driver (gs_usb, peak_usb, "
                f"kvaser_usb); then {setup}",
            )
        ]
    ntype = facts.read_file(f"/sys/class/net/{ch}/type")
    if ntype is not None and ntype != "280":
        return [
            Finding(
                FAIL,
                name,
                f"{ch} is not a CAN device (ARPHRD type {ntype}, want 280)",
                "set hardware.can.channel to the CAN interface (`ip -br link`)",
            )
        ]
    res = facts.run_command(["ip", "-details", "-json", "link", "show", ch])
    if res is None:
        return [
            Finding(
                WARN,
                name,
                f"{ch} present; `ip` not installed, so bitrate and state are unchecked",
                "sudo apt-get install iproute2",
            )
        ]
    if res.returncode != 0:
        return [
            Finding(
                FAIL, name, f"`ip link show {ch}` failed: {res.stderr.strip()}", setup
            )
        ]
    link = json.loads(res.stdout)[0]
    out: list[Finding] = [Finding(PASS, name, f"{ch} present (txqueuelen {link.get('txqlen')})")]
    flags = link.get("flags", [])
    operstate = link.get("operstate", "?")
    if "UP" not in flags:
        out.append(Finding(FAIL, "can-up", f"{ch} is down (operstate {operstate})", setup))
    else:
        out.append(Finding(PASS, "can-up", f"{ch} up (operstate {operstate})"))
    info = (link.get("linkinfo") or {}).get("info_data") or {}
    kind = (link.get("linkinfo") or {}).get("info_kind", "?")
    bitrate = (info.get("bittiming") or {}).get("bitrate")
    if kind == "vcan":
        out.append(Finding(WARN, "can-bitrate", f"{ch} is a virtual vcan: no bitrate", ""))
    elif bitrate is None:
        out.append(
            Finding(FAIL, "can-bitrate", f"{ch}: no bit timing set (kind {kind})", setup)
        )
    elif int(bitrate) != cfg.can.bitrate:
        out.append(
            Finding(
                FAIL,
                "can-bitrate",
                f"{ch} at {bitrate} bit/s, configured {cfg.can.bitrate} bit/s",
                setup,
            )
        )
    else:
        out.append(Finding(PASS, "can-bitrate", f"{ch} at {bitrate} bit/s"))
    if kind != "vcan":
        out.append(_can_state(ch, info, setup))
    return out


def _can_state(ch: str, info: Mapping[str, Any], setup: str) -> Finding:
    state = str(info.get("state", "?"))
    restart_ms = info.get("restart_ms", 0)
    berr = info.get("berr_counter") or {}
    counters = f"tx errors {berr.get('tx', '?')}, rx errors {berr.get('rx', '?')}"
    if state == "BUS-OFF":
        return Finding(
            FAIL,
            "can-state",
            f"{ch} BUS-OFF ({counters})",
            "check termination (120 Ω at both ends), wiring and that every node uses the "
            f"same bitrate; then `sudo ip link set {ch} type can restart`",
        )
    if state == "STOPPED":
        return Finding(WARN, "can-state", f"{ch} controller STOPPED (interface down)", setup)
    if state in ("ERROR-PASSIVE", "ERROR-WARNING"):
        return Finding(
            WARN, "can-state", f"{ch} {state} ({counters})", "check termination and wiring"
        )
    if not restart_ms:
        return Finding(
            WARN,
            "can-state",
            f"{ch} {state}, but restart-ms 0: a bus-off would need a manual restart",
            setup,
        )
    return Finding(PASS, "can-state", f"{ch} {state}, restart-ms {restart_ms}")


def check_serial(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """The drives' serial port exists, is accessible, and its FTDI latency timer is 1 ms."""
    name = "serial-port"
    if cfg.backend != "serial":
        return [Finding(SKIP, name, f"not used (hardware.backend = {cfg.backend})")]
    port = cfg.serial.port
    if not facts.exists(port):
        return [
            Finding(
                FAIL,
                name,
                f"{port} not present",
                "plug in the USB-serial adapter; install deploy/udev/99-paradapt.rules with "
                "its serial number (udevadm info -a -n /dev/ttyUSB0 | grep serial) and run "
                "sudo udevadm control --reload && sudo udevadm trigger",
            )
        ]
    tty = os.path.basename(facts.realpath(port))
    out: list[Finding] = []
    if not facts.access_rw(port):
        out.append(
            Finding(
                FAIL,
                name,
                f"{port} -> /dev/{tty} present but not readable and writable by this user",
                "sudo usermod -aG dialout $USER (log in again), or run as the service user",
            )
        )
    else:
        out.append(Finding(PASS, name, f"{port} -> /dev/{tty}"))
    latency = facts.read_file(f"/sys/bus/usb-serial/devices/{tty}/latency_timer")
    lname = "serial-latency"
    if latency is None:
        out.append(
            Finding(
                WARN,
                lname,
                f"/dev/{tty} has no latency_timer (not an FTDI usb-serial adapter)",
                "check the adapter's own receive latency; FTDI adapters are known to work",
            )
        )
    elif latency.isdigit() and int(latency) <= WANT_LATENCY_TIMER_MS:
        out.append(Finding(PASS, lname, f"latency_timer {latency} ms"))
    else:
        out.append(
            Finding(
                FAIL,
                lname,
                f"latency_timer {latency} ms, want {WANT_LATENCY_TIMER_MS} ms: each reply "
                "waits that long in the adapter",
                "install deploy/udev/99-paradapt.rules (sets it at plug-in), or now: echo 1 | "
                f"sudo tee /sys/bus/usb-serial/devices/{tty}/latency_timer",
            )
        )
    return out


def check_cameras(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """Both cameras open and deliver the configured image size and frame rate."""
    if cfg.backend == "sim":
        return [Finding(SKIP, "cameras", "not used (hardware.backend = sim)")]
    cam = cfg.cameras
    out: list[Finding] = []
    for side, device in (("left", cam.left), ("right", cam.right)):
        name = f"camera-{side}"
        want = f"{cam.width}x{cam.height} at {cam.fps:g} Hz"
        if not facts.exists(device):
            out.append(
                Finding(
                    FAIL,
                    name,
                    f"{device} not present",
                    "plug in the camera; put its serial number (udevadm info -q property -n "
                    "/dev/video0 | grep ID_SERIAL_SHORT) in deploy/udev/99-paradapt.rules and "
                    "reload udev",
                )
            )
            continue
        probe = facts.open_camera(device, cam.width, cam.height, cam.fps)
        if not probe.opened:
            out.append(
                Finding(
                    FAIL,
                    name,
                    f"{device}: {probe.error or 'did not open'}",
                    "check the user is in the 'video' group and no other program holds it "
                    f"(fuser {device})",
                )
            )
        elif (probe.width, probe.height) != (cam.width, cam.height):
            out.append(
                Finding(
                    FAIL,
                    name,
                    f"{device} delivers {probe.width}x{probe.height}, configured "
                    f"{cam.width}x{cam.height}",
                    f"list its modes (v4l2-ctl -d {device} --list-formats-ext) and set "
                    "hardware.cameras.width/height to one it supports",
                )
            )
        elif probe.fps <= 0:
            out.append(
                Finding(
                    WARN,
                    name,
                    f"{device} {probe.width}x{probe.height}, driver reports no frame rate",
                    f"check the rate with v4l2-ctl -d {device} --stream-mmap --stream-count=200",
                )
            )
        elif probe.fps < FPS_TOLERANCE * cam.fps:
            out.append(
                Finding(
                    FAIL,
                    name,
                    f"{device} {probe.width}x{probe.height} at {probe.fps:g} Hz, want {want}",
                    "choose a pixel format that reaches the rate (MJPG), lower the exposure, "
                    "or lower hardware.cameras.fps",
                )
            )
        else:
            out.append(Finding(PASS, name, f"{device} {want} (driver reports {probe.fps:g} Hz)"))
    return out


def check_calibration(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """The stereo calibration file exists and was made at the cameras' image size."""
    name = "calibration"
    if cfg.backend == "sim":
        return [Finding(SKIP, name, "not used (hardware.backend = sim)")]
    path = cfg.calibration
    redo = f"run `paradapt calibrate` with the cameras at {cfg.cameras.width}x{cfg.cameras.height}"
    if not facts.exists(path):
        return [Finding(FAIL, name, f"{path} not present", f"{redo} (it writes {path})")]
    try:
        info = facts.load_calibration(path)
    except ValueError as exc:
        return [Finding(FAIL, name, str(exc), redo)]
    want = (cfg.cameras.width, cfg.cameras.height)
    if not info.sizes:
        return [
            Finding(
                FAIL,
                name,
                f"{path} holds no image size (looked for {', '.join(info.looked_for)})",
                redo,
            )
        ]
    wrong = {k: v for k, v in info.sizes.items() if v != want}
    found = ", ".join(f"{k} = {w}x{h}" for k, (w, h) in info.sizes.items())
    if wrong:
        transposed = any(v == (want[1], want[0]) for v in wrong.values())
        hint = " (stored as height x width?)" if transposed else ""
        return [
            Finding(
                FAIL,
                name,
                f"{path}: {found}{hint}, cameras configured {want[0]}x{want[1]}",
                redo,
            )
        ]
    return [Finding(PASS, name, f"{path}: {found} matches the cameras")]


def check_bus_load(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """The configured message set fits the CAN bitrate or serial baud rate with margin."""
    name = "bus-load"
    if cfg.backend == "sim":
        return [Finding(SKIP, name, "not used (hardware.backend = sim)")]
    if cfg.backend == "cia402":  # the CANopen PDO set (check_cia402_bus_load)
        return check_cia402_bus_load(cfg, facts)
    if cfg.backend == "odrive":  # the CAN Simple set (check_odrive_bus_load)
        return check_odrive_bus_load(cfg, facts)
    reinstall = "reinstall paradapt (pip install -e .): firmware_bridge.busload is missing"
    # one verdict for both links: the load (and its description) differs, the rule does not
    try:
        if cfg.backend == "serial":
            sload = facts.serial_link_load(cfg.rate_hz, cfg.n_drives, cfg.serial.baudrate)
            what = (
                f"{cfg.n_drives} drives at {cfg.rate_hz:g} Hz on {cfg.serial.baudrate} baud: "
                f"{sload.to_firmware:.0%} to the drives, {sload.from_firmware:.0%} back"
            )
            worst, knob = float(sload.worst), "hardware.serial.baudrate"
        else:
            load = facts.message_set_load(cfg.rate_hz, cfg.n_drives, cfg.can.bitrate)
            what = (
                f"{cfg.n_drives} drives at {cfg.rate_hz:g} Hz on {cfg.can.bitrate} bit/s: "
                f"{load.nominal:.0%} nominal, {load.worst_case:.0%} worst case, "
                f"{load.frames_per_s:g} frames/s"
            )
            worst, knob = float(load.worst_case), "hardware.can.bitrate"
    except ImportError as exc:
        return [Finding(FAIL, name, f"bus-load model unavailable ({exc})", reinstall)]
    if worst > MAX_BUS_LOAD:
        return [
            Finding(
                FAIL,
                name,
                f"{what} > {MAX_BUS_LOAD:.0%} allowed",
                f"set {knob} to 1000000 (drives and adapter), or lower hardware.rate_hz",
            )
        ]
    return [Finding(PASS, name, f"{what} <= {MAX_BUS_LOAD:.0%}")]


#: The checks in report order.
CHECKS: tuple[tuple[str, Check], ...] = (
    ("rt-priority", check_rt_priority),
    ("memlock", check_memlock),
    ("kernel-preemption", check_preemption),
    ("cpu-governor", check_governor),
    ("can-interface", check_can),
    ("serial-port", check_serial),
    ("cameras", check_cameras),
    ("calibration", check_calibration),
    ("bus-load", check_bus_load),
    ("cia402-drives", lambda cfg, facts: check_cia402_drives(cfg, facts)),
    ("odrive-drives", lambda cfg, facts: check_odrive_drives(cfg, facts)),
)


def run_checks(
    cfg: DoctorConfig,
    facts: SystemFacts | None = None,
    checks: Sequence[tuple[str, Check]] = CHECKS,
) -> list[Finding]:
    """Run every check; never raises (a check that raises becomes a FAIL line naming it)."""
    facts = facts or SystemFacts()
    out: list[Finding] = []
    for name, check in checks:
        try:
            out.extend(check(cfg, facts))
        except Exception as exc:  # the doctor must report, not crash
            out.append(
                Finding(
                    FAIL,
                    name,
                    f"the check itself failed: {type(exc).__name__}: {exc}",
                    "report this as a paradapt bug with the line above",
                )
            )
    return out


def failed(findings: Sequence[Finding]) -> bool:
    """True when any finding is a FAIL."""
    return any(f.status == FAIL for f in findings)


def _rlim(value: int) -> str:
    return "unlimited" if value == RLIM_INFINITY else str(value)


# --------------------------------------------------------------------------------------
# cia402 backend (commercial CANopen drives): the drives and the PDO set's bus load


def check_cia402_drives(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """Each configured CiA 402 node answers an SDO read of 0x1018, its EDS matches the
    identity, mode 10 and the PDO mapping can be set (one line per node)."""
    name = "cia402-drives"
    if cfg.backend != "cia402":
        return []  # no line at all: the other backends' reports stay as they were
    from hal.config import HardwareConfigError

    out = []
    try:
        probed = facts.cia402_probe(cfg.source)
    except HardwareConfigError as exc:  # the validator ``run`` uses, its message
        return [Finding(FAIL, name, str(exc), "fix hardware.cia402 in the --config file "
                        "(paradapt run refuses the same file with this message)")]
    for ok, node, text in probed:
        if ok:
            out.append(Finding(PASS, name, f"node {node}: {text}"))
        elif node == 0:  # the bus itself
            out.append(Finding(FAIL, name, text, "set up the CAN interface first: section 4a "
                               "of deploy/README.md (sudo deploy/can-setup.sh)"))
        else:
            out.append(Finding(FAIL, name, text,
                               "check power, node id and bitrate in the drive's vendor tool; "
                               "the EDS in hardware.cia402.drives[].eds; see deploy/README.md, "
                               "'Commercial CANopen drives'"))
    return out


def check_cia402_bus_load(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """SYNC + RPDOs + TPDOs (+ heartbeats) fit the CAN bitrate within the budget."""
    from hal.cia402_codec import max_rate_hz, pdo_set_load

    name = "bus-load"
    load6 = pdo_set_load(cfg.rate_hz, cfg.n_drives, cfg.can.bitrate, tpdo_bytes=6)
    load8 = pdo_set_load(cfg.rate_hz, cfg.n_drives, cfg.can.bitrate, tpdo_bytes=8)
    what = (f"CiA 402 PDO set, {cfg.n_drives} drives at {cfg.rate_hz:g} Hz on {cfg.can.bitrate} "
            f"bit/s: {load6.worst_case:.1%} worst case with 6-byte TPDOs, {load8.worst_case:.1%} "
            f"with torque actual (8 bytes)")
    if load6.worst_case > MAX_BUS_LOAD:
        top = max_rate_hz(cfg.n_drives, cfg.can.bitrate, MAX_BUS_LOAD, tpdo_bytes=6)
        return [Finding(FAIL, name, f"{what} > {MAX_BUS_LOAD:.0%} allowed",
                        f"set hardware.can.bitrate to 1000000, or hardware.rate_hz <= {top:g}")]
    note = "" if load8.worst_case <= MAX_BUS_LOAD else "; torque actual left out of the TPDO"
    return [Finding(PASS, name, f"{what} <= {MAX_BUS_LOAD:.0%}{note}")]


# --------------------------------------------------------------------------------------
# odrive backend (ODrive CAN Simple): the axes and the message set's bus load


def check_odrive_drives(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """Each configured ODrive axis answers Get_Version, has no active error, and its torque
    constant and limits agree with the configuration (one line per axis; nothing armed)."""
    name = "odrive-drives"
    if cfg.backend != "odrive":
        return []  # no line at all: the other backends' reports stay as they were
    out = []
    for ok, node, text in facts.odrive_probe(cfg.source):
        if ok:
            out.append(Finding(PASS, name, f"node {node}: {text}"))
        elif node < 0:  # the bus itself
            out.append(Finding(FAIL, name, text, "set up the CAN interface first: section 4a "
                               "of deploy/README.md (sudo deploy/can-setup.sh)"))
        else:
            out.append(Finding(FAIL, name, text,
                               "check power, axis.config.can.node_id and the bitrate in "
                               "odrivetool; the values named against robot.drives and "
                               "hardware.odrive (docs/hardware/odrive.md)"))
    return out


def check_odrive_bus_load(cfg: DoctorConfig, facts: SystemFacts) -> list[Finding]:
    """Set_Input_Torque + estimates per period, heartbeat, Get_Error and bus V/I fit the CAN
    bitrate within the budget."""
    from hal.odrive_codec import max_rate_hz, message_set_load

    name = "bus-load"
    _hw, ocfg = facts.odrive_config(cfg.source)
    periods = {"heartbeat_period_s": ocfg.heartbeat_period_s,
               "error_period_s": ocfg.error_period_s, "bus_vi_period_s": ocfg.bus_vi_period_s}
    load = message_set_load(cfg.rate_hz, cfg.n_drives, cfg.can.bitrate, **periods)
    what = (f"ODrive CAN Simple set, {cfg.n_drives} axes at {cfg.rate_hz:g} Hz on "
            f"{cfg.can.bitrate} bit/s: {load.worst_case:.1%} worst case, {load.nominal:.1%} nominal")
    if load.worst_case > MAX_BUS_LOAD:
        from hal.odrive_codec import streamable_rate_hz

        top = streamable_rate_hz(max_rate_hz(cfg.n_drives, cfg.can.bitrate, MAX_BUS_LOAD, **periods))
        return [Finding(FAIL, name, f"{what} > {MAX_BUS_LOAD:.0%} allowed",
                        f"set hardware.can.bitrate to 1000000, lengthen hardware.odrive's "
                        f"heartbeat/error periods, or hardware.rate_hz <= {top:.6g} (1000 / n Hz)")]
    return [Finding(PASS, name, f"{what} <= {MAX_BUS_LOAD:.0%}")]
