"""Camera checks: both cameras deliver the configured size and rate, and the stereo
calibration was made at that size."""

from __future__ import annotations

from paradapt.doctor.config import FPS_TOLERANCE, DoctorConfig
from paradapt.doctor.facts import SystemFacts
from paradapt.doctor.findings import FAIL, PASS, SKIP, WARN, Finding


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
