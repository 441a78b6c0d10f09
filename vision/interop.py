"""Stereo calibrations written by other tools, read into :class:`StereoCalibration`.

Formats (:func:`load_calibration` picks by content, the same call for every one):

* **paradapt** — the project's own FileStorage file (:func:`vision.calibration.load`).
* **OpenCV stereo FileStorage** — ``M1``, ``D1``, ``M2``, ``D2``, ``R``, ``T`` as
  OpenCV's ``stereo_calib`` sample writes them: one file holding all six, or its
  ``intrinsics.yml`` (M1, D1, M2, D2) with ``extrinsics.yml`` (R, T) beside it or named
  as ``INTRINSICS,EXTRINSICS``. The sample writes no image size: it is taken from
  ``image_width``/``image_height`` or ``imageSize`` when present, else from the caller
  (the tracker's configured resolution); with neither the file is refused.
* **ROS camera_info pair** — two ``camera_info`` YAML files (``LEFT,RIGHT``, or a
  directory holding ``left.yaml`` and ``right.yaml``, as ``camera_calibration`` and
  :func:`vision.calibration.save_ros_camera_info` write them). The pair's extrinsics
  are recovered from the rectification: with R1, R2 the rectification rotations and
  P2's last column t' (f·Tx, f·Ty, Tz), ``R = R2ᵀ R1`` and ``T = R2ᵀ t'/f``.
* **Kalibr camchain YAML** — ``cam0``/``cam1`` with ``intrinsics: [fu, fv, pu, pv]``,
  ``distortion_coeffs``, ``resolution`` and cam1's ``T_cn_cnm1`` (p_cam1 = T p_cam0).

None of the foreign formats holds the robot's task-frame registration, which the
tracker needs: import such a file with ``paradapt calibrate --from FILE
--register-board LEFT RIGHT --out stereo.yaml`` (or ``--register-points``).

Only OpenCV's standard lens model is read (ROS ``plumb_bob`` / ``rational_polynomial``,
Kalibr ``radtan``); fisheye models (ROS ``equidistant``, Kalibr ``equidistant``) and
non-pinhole Kalibr cameras are refused with a message saying so: the tracker undistorts
with ``cv2.undistortPoints``, which does not apply them.
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vision.calibration import SCHEMA, StereoCalibration, load, ros_distortion_model
from vision.errors import CalibrationFileError

#: coefficient counts each ROS model carries (plumb_bob: k1 k2 p1 p2 k3; rational:
#: k1 k2 p1 p2 k3 k4 k5 k6)
ROS_COUNTS = {"plumb_bob": (4, 5), "rational_polynomial": (8,)}

__all__ = ["FORMATS", "detect_format", "load_calibration", "ros_distortion_model"]

FORMATS = ("paradapt", "opencv-stereo", "ros-camera-info", "kalibr")


def load_calibration(spec: str | os.PathLike[str],
                     image_size: tuple[int, int] | None = None) -> StereoCalibration:
    """Read a stereo calibration in any of :data:`FORMATS`.

    Args:
        spec: a file, a directory (ROS ``left.yaml`` + ``right.yaml``), or two files
            ``A,B`` (a ROS pair, or OpenCV's intrinsics + extrinsics).
        image_size: (width, height) the cameras deliver: a calibration for another size
            is refused; also the size of an OpenCV file that stores none.
    Raises:
        CalibrationFileError: unreadable or unrecognised file(s), a missing or misshaped
            entry, an unsupported lens model, or another image size (the message names
            the file and the entry).
    """
    text = os.fspath(spec)
    parts = [Path(p) for p in text.split(",")] if "," in text and not Path(text).exists() \
        else [Path(text)]
    if len(parts) == 1 and parts[0].is_dir():
        d = parts[0]
        parts = [d / "left.yaml", d / "right.yaml"]
        if not all(p.is_file() for p in parts):
            raise CalibrationFileError(f"calibration directory {d}: expected left.yaml and "
                                       f"right.yaml (ROS camera_info files)")
    for p in parts:
        _check_file(p)
    if len(parts) > 2:
        raise CalibrationFileError(f"calibration {text!r}: {len(parts)} files; expected one, "
                                   f"or two (ROS LEFT,RIGHT or OpenCV INTRINSICS,EXTRINSICS)")
    kind = detect_format(parts[0])
    if len(parts) == 2 and kind not in ("ros-camera-info", "opencv-stereo"):
        raise CalibrationFileError(f"calibration {text!r}: two files are a ROS camera_info "
                                   f"pair or OpenCV intrinsics,extrinsics; {parts[0]} is {kind}")
    if kind == "paradapt":
        calib = load(parts[0], image_size)
        check_values(calib, text)
        return calib
    if kind == "opencv-stereo":
        calib = _load_opencv(parts, image_size)
    elif kind == "ros-camera-info":
        if len(parts) != 2:
            raise CalibrationFileError(
                f"{parts[0]} is one ROS camera_info file; a stereo calibration needs the pair: "
                f"give LEFT,RIGHT or a directory with left.yaml and right.yaml")
        calib = _load_ros(parts[0], parts[1])
    else:
        calib = _load_kalibr(parts[0])
    _check_size(calib, image_size, text)
    check_values(calib, text)
    return calib


#: size cap of one calibration file, bytes (a calibration is a few KiB)
MAX_CALIBRATION_BYTES = 1 << 20
#: image width and height allowed, px
IMAGE_SIDE_PX = (16, 16384)
#: focal lengths allowed, px
FOCAL_PX = (1.0, 1e6)


def _check_file(p: Path) -> None:
    """A calibration file must be a regular file of at most :data:`MAX_CALIBRATION_BYTES`:
    a FIFO, a device or a directory is refused naming it, without opening it (``vision``
    stands alone, so this is its own check; ``paradapt calibrate`` also reads every file
    through the project's reader first)."""
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise CalibrationFileError(f"calibration file {p} does not exist") from None
    except OSError as exc:
        raise CalibrationFileError(f"calibration file {p}: cannot read it "
                                   f"({exc.strerror or exc})") from None
    if not stat.S_ISREG(st.st_mode):
        raise CalibrationFileError(f"calibration file {p}: not a regular file (a FIFO, a "
                                   "device or a directory)")
    if st.st_size > MAX_CALIBRATION_BYTES:
        raise CalibrationFileError(f"calibration file {p}: {st.st_size} bytes; allowed at most "
                                   f"{MAX_CALIBRATION_BYTES}")


def check_values(calib: StereoCalibration, src: str) -> None:
    """Refuse values no camera has: image sides outside :data:`IMAGE_SIDE_PX`, focal
    lengths outside :data:`FOCAL_PX` (a zero focal length makes every triangulated point
    infinite), a principal point outside the image, a rotation R that is not one, a zero
    or non-finite baseline T."""
    w, h = (int(v) for v in calib.image_size)
    lo, hi = IMAGE_SIDE_PX
    if not (lo <= w <= hi and lo <= h <= hi):
        raise CalibrationFileError(f"calibration {src}: image size {w}x{h} px; allowed "
                                   f"[{lo}, {hi}] px per side")
    for name, k in (("left", calib.K1), ("right", calib.K2)):
        fx, fy, cx, cy = float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2])
        flo, fhi = FOCAL_PX
        if not (flo <= fx <= fhi and flo <= fy <= fhi):
            raise CalibrationFileError(f"calibration {src}: {name} focal lengths fx={fx:g}, "
                                       f"fy={fy:g} px; allowed [{flo:g}, {fhi:g}] px")
        if not (0.0 <= cx <= w and 0.0 <= cy <= h):
            raise CalibrationFileError(f"calibration {src}: {name} principal point ({cx:g}, "
                                       f"{cy:g}) px outside the {w}x{h} image")
    r = np.asarray(calib.R, dtype=float)
    if not (np.all(np.isfinite(r)) and np.allclose(r @ r.T, np.eye(3), atol=1e-4)
            and np.linalg.det(r) > 0):
        raise CalibrationFileError(f"calibration {src}: R is not a rotation matrix")
    t = np.asarray(calib.T, dtype=float).reshape(-1)
    if not (np.all(np.isfinite(t)) and 1e-4 <= float(np.linalg.norm(t)) <= 100.0):
        raise CalibrationFileError(f"calibration {src}: baseline |T| = "
                                   f"{float(np.linalg.norm(t)):g} m; allowed [0.0001, 100] m")


def detect_format(path: Path) -> str:
    """Which of :data:`FORMATS` a file is, from its content.

    Raises:
        CalibrationFileError: none of them.
    """
    _check_file(path)
    head = path.read_bytes()[:200_000].decode("utf-8", errors="replace")
    if "opencv-matrix" in head or head.startswith("%YAML"):
        fs = _open_fs(path)
        try:
            if fs.getNode("schema").string() == SCHEMA:
                return "paradapt"
            if not fs.getNode("M1").empty() or not fs.getNode("R").empty():
                return "opencv-stereo"
        finally:
            fs.release()
    doc = _yaml(path)
    if isinstance(doc, dict):
        if "cam0" in doc and isinstance(doc["cam0"], dict) and "intrinsics" in doc["cam0"]:
            return "kalibr"
        if "camera_matrix" in doc and "distortion_coefficients" in doc:
            return "ros-camera-info"
    raise CalibrationFileError(
        f"calibration file {path}: not a format this build reads ({', '.join(FORMATS)}): no "
        f"paradapt schema, no M1/D1/M2/D2/R/T, no ROS camera_matrix, no Kalibr cam0")


def _open_fs(path: Path) -> Any:
    try:
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        raise CalibrationFileError(f"calibration file {path} is not FileStorage YAML") from exc
    if not fs.isOpened():
        raise CalibrationFileError(f"calibration file {path} cannot be opened")
    return fs


def _yaml(path: Path) -> Any:
    """A ROS / Kalibr YAML file: UTF-8 text of at most :data:`MAX_CALIBRATION_BYTES`, with
    no anchors or aliases (neither format uses them; an alias bomb would grow to
    gigabytes once the value is copied) and no tags."""
    import yaml

    _check_file(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CalibrationFileError(f"calibration file {path} is not UTF-8 text (byte at offset "
                                   f"{exc.start})") from None
    if text.startswith("%YAML"):  # FileStorage's directive, which PyYAML 1.1 refuses
        text = text.split("\n", 1)[1] if "\n" in text else ""
    try:
        for ev in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(ev, yaml.AliasEvent) or getattr(ev, "anchor", None):
                raise CalibrationFileError(f"calibration file {path}: uses YAML anchors or "
                                           "aliases, which calibration files never need; "
                                           "refused")
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        msg = " ".join(str(exc).split())[:300]
        raise CalibrationFileError(f"calibration file {path} is not valid YAML: {msg}") from None


def _mat(value: Any, shape: tuple[int, ...] | None, where: str) -> np.ndarray:
    """A finite float array of ``shape`` (None: a distortion vector, any allowed length)."""
    try:
        m = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CalibrationFileError(f"{where}: not numbers ({exc})") from None
    if shape is None:
        m = m.reshape(-1)
        if m.size not in (4, 5, 8, 12, 14):
            raise CalibrationFileError(f"{where}: {m.size} distortion coefficients; allowed 4, "
                                       f"5, 8, 12 or 14")
    else:
        if m.size != math.prod(shape):
            raise CalibrationFileError(f"{where}: shape {m.shape}; expected {shape}")
        m = m.reshape(shape)
    if not np.all(np.isfinite(m)):
        raise CalibrationFileError(f"{where}: not finite")
    return m


def _check_size(calib: StereoCalibration, image_size: tuple[int, int] | None, src: str) -> None:
    if image_size is not None and tuple(image_size) != tuple(calib.image_size):
        w, h = calib.image_size
        raise CalibrationFileError(
            f"calibration {src} is for {w}x{h} images; the cameras deliver "
            f"{image_size[0]}x{image_size[1]}: recalibrate at that size")


# OpenCV stereo FileStorage -------------------------------------------------------------

def _load_opencv(parts: list[Path], image_size: tuple[int, int] | None) -> StereoCalibration:
    files = list(parts)
    if len(files) == 1:
        fs = _open_fs(files[0])
        try:
            missing_rt = fs.getNode("R").empty() or fs.getNode("T").empty()
        finally:
            fs.release()
        if missing_rt:  # the sample's intrinsics.yml: extrinsics.yml beside it
            for name in ("extrinsics.yml", "extrinsics.yaml"):
                if (files[0].parent / name).is_file():
                    files.append(files[0].parent / name)
                    break
            else:
                raise CalibrationFileError(
                    f"calibration file {files[0]}: no R and T, and no extrinsics.yml beside "
                    f"it; give INTRINSICS,EXTRINSICS")
    found: dict[str, np.ndarray] = {}
    size: tuple[int, int] | None = None
    rms = float("nan")
    shapes: dict[str, tuple[int, ...] | None] = {"M1": (3, 3), "D1": None, "M2": (3, 3),
                                                 "D2": None, "R": (3, 3), "T": (3,)}
    for f in files:
        fs = _open_fs(f)
        try:
            for key, shape in shapes.items():
                node = fs.getNode(key)
                if node.empty() or key in found:
                    continue
                m = node.mat()
                if m is None:
                    raise CalibrationFileError(f"calibration file {f}: {key} is not a matrix")
                if key == "R" and np.asarray(m).size == 3:  # a rotation vector
                    m = cv2.Rodrigues(np.asarray(m, float).reshape(3, 1))[0]
                found[key] = _mat(m, shape, f"calibration file {f}: {key}")
            w, h = fs.getNode("image_width"), fs.getNode("image_height")
            if not w.empty() and not h.empty():
                size = (int(w.real()), int(h.real()))
            for key in ("imageSize", "image_size"):
                node = fs.getNode(key)
                if size is None and not node.empty():
                    seq = ([node.at(i).real() for i in range(node.size())] if node.isSeq()
                           else np.asarray(node.mat()).reshape(-1).tolist())
                    if len(seq) == 2:
                        size = (int(seq[0]), int(seq[1]))
            node = fs.getNode("rms")
            if not node.empty():
                rms = float(node.real())
        finally:
            fs.release()
    missing = [k for k in shapes if k not in found]
    if missing:
        raise CalibrationFileError(f"OpenCV stereo calibration {', '.join(map(str, files))}: "
                                   f"{', '.join(missing)} missing")
    if size is None:
        if image_size is None:
            raise CalibrationFileError(
                f"OpenCV stereo calibration {files[0]} stores no image size (image_width/"
                f"image_height or imageSize) and none was given: pass the cameras' resolution")
        size = (int(image_size[0]), int(image_size[1]))
    if min(size) <= 0:
        raise CalibrationFileError(f"OpenCV stereo calibration {files[0]}: image size {size} invalid")
    return StereoCalibration(K1=found["M1"], D1=found["D1"], K2=found["M2"], D2=found["D2"],
                             R=found["R"], T=found["T"], image_size=size, rms_px=rms,
                             info={"source": f"opencv-stereo:{files[0].name}"})


# ROS camera_info -----------------------------------------------------------------------

def _ros_matrix(doc: dict[str, Any], key: str, shape: tuple[int, int], where: str) -> np.ndarray:
    node = doc.get(key)
    if not isinstance(node, dict) or "data" not in node:
        raise CalibrationFileError(f"{where}: {key} missing (a mapping with rows, cols, data)")
    return _mat(node["data"], shape, f"{where}: {key}")


def _ros_camera(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                      tuple[int, int]]:
    doc = _yaml(path)
    where = f"ROS camera_info {path}"
    if not isinstance(doc, dict):
        raise CalibrationFileError(f"{where}: not a mapping")
    model = str(doc.get("distortion_model", "plumb_bob"))
    if model not in ROS_COUNTS:
        raise CalibrationFileError(f"{where}: distortion_model {model!r} is not read by this "
                                   f"build; allowed: {', '.join(ROS_COUNTS)} (OpenCV's standard "
                                   f"model; fisheye is not applied by the tracker)")
    K = _ros_matrix(doc, "camera_matrix", (3, 3), where)
    dnode = doc.get("distortion_coefficients")
    if not isinstance(dnode, dict) or "data" not in dnode:
        raise CalibrationFileError(f"{where}: distortion_coefficients missing")
    D = _mat(dnode["data"], None, f"{where}: distortion_coefficients")
    if D.size not in ROS_COUNTS[model]:
        raise CalibrationFileError(f"{where}: {D.size} coefficients for distortion_model "
                                   f"{model}; it has {' or '.join(map(str, ROS_COUNTS[model]))}")
    Rr = _ros_matrix(doc, "rectification_matrix", (3, 3), where)
    P = _ros_matrix(doc, "projection_matrix", (3, 4), where)
    try:
        size = (int(doc["image_width"]), int(doc["image_height"]))
    except (KeyError, TypeError, ValueError):
        raise CalibrationFileError(f"{where}: image_width / image_height missing") from None
    return K, D, Rr, P, size


def _load_ros(left: Path, right: Path) -> StereoCalibration:
    K1, D1, R1, _P1, size1 = _ros_camera(left)
    K2, D2, R2, P2, size2 = _ros_camera(right)
    if size1 != size2:
        raise CalibrationFileError(f"ROS camera_info pair {left}, {right}: image sizes {size1} "
                                   f"and {size2} differ")
    if abs(P2[0, 3]) < 1e-300 and abs(P2[1, 3]) < 1e-300:
        raise CalibrationFileError(
            f"ROS camera_info {right}: projection_matrix has no baseline (P[0,3] = P[1,3] = 0);"
            f" give the pair with the right camera second")
    # p_rect_right = p_rect_left + t'/f in the rectified frames (stereoRectify's P2)
    t_rect = np.array([P2[0, 3] / P2[0, 0], P2[1, 3] / P2[1, 1], P2[2, 3]])
    R = R2.T @ R1
    T = R2.T @ t_rect
    return StereoCalibration(K1=K1, D1=D1, K2=K2, D2=D2, R=R, T=T, image_size=size1,
                             info={"source": f"ros-camera-info:{left.name},{right.name}"})


# Kalibr camchain -----------------------------------------------------------------------

def _kalibr_camera(doc: dict[str, Any], name: str, where: str) -> tuple[np.ndarray, np.ndarray,
                                                                       tuple[int, int]]:
    cam = doc.get(name)
    if not isinstance(cam, dict):
        raise CalibrationFileError(f"{where}: {name} missing")
    model = str(cam.get("camera_model", "pinhole"))
    if model != "pinhole":
        raise CalibrationFileError(f"{where}: {name}.camera_model {model!r}; allowed: pinhole")
    dmodel = str(cam.get("distortion_model", "radtan"))
    if dmodel not in ("radtan", "none"):
        raise CalibrationFileError(f"{where}: {name}.distortion_model {dmodel!r}; allowed: "
                                   f"radtan (OpenCV's k1 k2 p1 p2), none")
    fu, fv, pu, pv = _mat(cam.get("intrinsics"), (4,), f"{where}: {name}.intrinsics")
    K = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
    D = (np.zeros(4) if dmodel == "none" else
         _mat(cam.get("distortion_coeffs"), (4,), f"{where}: {name}.distortion_coeffs"))
    res = _mat(cam.get("resolution"), (2,), f"{where}: {name}.resolution")
    return K, D, (int(res[0]), int(res[1]))


def _load_kalibr(path: Path) -> StereoCalibration:
    doc = _yaml(path)
    where = f"Kalibr camchain {path}"
    K1, D1, size1 = _kalibr_camera(doc, "cam0", where)
    K2, D2, size2 = _kalibr_camera(doc, "cam1", where)
    if size1 != size2:
        raise CalibrationFileError(f"{where}: cam0 and cam1 resolutions {size1}, {size2} differ")
    Tm = _mat(doc["cam1"].get("T_cn_cnm1"), (4, 4), f"{where}: cam1.T_cn_cnm1")
    R = Tm[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
        raise CalibrationFileError(f"{where}: cam1.T_cn_cnm1 has no rotation in its top-left 3x3")
    return StereoCalibration(K1=K1, D1=D1, K2=K2, D2=D2, R=R.copy(), T=Tm[:3, 3].copy(),
                             image_size=size1, info={"source": f"kalibr:{path.name}"})
