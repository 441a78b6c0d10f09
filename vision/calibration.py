"""Stereo calibration: each camera alone, then the pair with intrinsics fixed, then an
optional joint refinement; outlier views dropped; a half-split cross-check; the
registration of the robot's task frame; file I/O (OpenCV FileStorage YAML) and ROS
camera_info export.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from vision.boards import BoardDetection, BoardDetector, BoardSpec
from vision.errors import CalibrationError, CalibrationFileError
from vision.geometry import rigid_fit, triangulate, undistort

#: Schema name and version written into (and required from) every calibration file.
SCHEMA = "paradapt-stereo-calibration"
SCHEMA_VERSION = 1

#: Fewest corners a view must show to be used (ChArUco views can be partial).
MIN_CORNERS = 8

_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)


@dataclass
class StereoCalibration:
    """A calibrated stereo pair and, once registered, its pose in the task frame.

    Attributes:
        K1, D1, K2, D2: left / right intrinsic matrix (px) and distortion (k1 k2 p1 p2 k3).
        R, T: right camera w.r.t. the left, ``p_right = R p_left + T``, T in m.
        image_size: (width, height), px, of both cameras.
        rms_px: stereo reprojection RMS of the calibration, px.
        R_task_cam, t_task_cam: ``p_task = R_task_cam p_left + t_task_cam`` (m), or None
            before registration.
        registration_rms_m: residual of the registration fit, m (NaN if none).
        info: free-form strings kept in the file (board, date, ...).
    """

    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    image_size: tuple[int, int]
    rms_px: float = float("nan")
    R_task_cam: np.ndarray | None = None
    t_task_cam: np.ndarray | None = None
    registration_rms_m: float = float("nan")
    info: dict[str, str] = field(default_factory=dict)

    @property
    def baseline_m(self) -> float:
        """Distance between the optical centres, m."""
        return float(np.linalg.norm(self.T))

    @property
    def registered(self) -> bool:
        """True when the camera→task transform is known."""
        return self._task_pose() is not None

    def _task_pose(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(R_task_cam, t_task_cam) once registered, else None."""
        if self.R_task_cam is None or self.t_task_cam is None:
            return None
        return self.R_task_cam, self.t_task_cam

    def triangulate_px(
        self, uv_left: np.ndarray, uv_right: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Points in the left camera frame (N, 3) and ray gaps (N,), m, from pixels."""
        return triangulate(
            undistort(self.K1, self.D1, uv_left),
            undistort(self.K2, self.D2, uv_right),
            self.R,
            self.T,
        )

    def to_task(self, p_cam: np.ndarray) -> np.ndarray:
        """Left-camera points (N, 3) expressed in the task frame (N, 3), m."""
        pose = self._task_pose()
        if pose is None:
            raise CalibrationError(
                "calibration has no task-frame registration; register it with "
                "`paradapt calibrate --register-board ...` or --register-points"
            )
        R_task_cam, t_task_cam = pose
        return np.asarray(p_cam, float).reshape(-1, 3) @ R_task_cam.T + t_task_cam

    def summary(self) -> dict[str, object]:
        """The JSON fields a calibration file carries (K, D, image_size per camera, R, T in m)."""

        def cam(K: np.ndarray, D: np.ndarray) -> dict[str, object]:
            return {
                "K": K.tolist(),
                "D": D.reshape(-1).tolist(),
                "image_size": list(self.image_size),
            }

        out: dict[str, object] = {
            "rms_px": self.rms_px,
            "left": cam(self.K1, self.D1),
            "right": cam(self.K2, self.D2),
            "R": self.R.tolist(),
            "T": self.T.reshape(-1).tolist(),
            "baseline_m": self.baseline_m,
        }
        pose = self._task_pose()
        if pose is not None:
            out["R_task_cam"] = pose[0].tolist()
            out["t_task_cam"] = pose[1].reshape(-1).tolist()
            out["registration_rms_m"] = self.registration_rms_m
        return out


@dataclass
class CalibrationReport:
    """What a calibration run found, beside the calibration itself.

    Attributes:
        calibration: the result.
        per_view_rms_px: per kept view, [left, right] reprojection RMS, px.
        view_names: names of the kept views (same order).
        dropped_views: {"name", "reason"} per view not used.
        half_split: disagreement of two calibrations made from the even and odd views
            (``fx_left_rel`` etc. relative, ``cx_left_px`` etc. in px, ``baseline_rel``);
            empty when too few views to split.
        residuals: per kept view, (left, right) residual vectors (N, 2), px, for plots.
        mono_rms_px: RMS of each camera's own calibration, px.
    """

    calibration: StereoCalibration
    per_view_rms_px: list[list[float]]
    view_names: list[str]
    dropped_views: list[dict[str, str]]
    half_split: dict[str, float]
    residuals: list[tuple[np.ndarray, np.ndarray]]
    mono_rms_px: tuple[float, float]

    def to_json(self) -> dict[str, object]:
        """The ``--json`` document of ``paradapt calibrate``."""
        out = self.calibration.summary()
        out.update(
            {
                "per_view_rms_px": self.per_view_rms_px,
                "views": self.view_names,
                "dropped_views": self.dropped_views,
                "half_split": self.half_split,
                "mono_rms_px": list(self.mono_rms_px),
            }
        )
        return out


@dataclass
class _View:
    name: str
    left: BoardDetection
    right: BoardDetection


def _common(view: _View) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ids = np.intersect1d(view.left.ids, view.right.ids)
    il = np.searchsorted(view.left.ids, ids)
    ir = np.searchsorted(view.right.ids, ids)
    return view.left.object_points[il], view.left.image_points[il], view.right.image_points[ir]


def _flags(fix_k3: bool) -> int:
    return cv2.CALIB_FIX_K3 if fix_k3 else 0


def _calibrate_views(
    views: Sequence[_View], image_size: tuple[int, int], *, fix_k3: bool, joint: bool
) -> tuple[StereoCalibration, np.ndarray, tuple[float, float], list[np.ndarray]]:
    """Mono, then stereo with fixed intrinsics, then (optionally) joint refinement.

    Returns (calibration, per-view errors (V, 2), mono rms, left rvecs/tvecs).
    """
    obj, img_l, img_r = [], [], []
    for v in views:
        o, a, b = _common(v)
        obj.append(o.astype(np.float32))
        img_l.append(a.reshape(-1, 1, 2).astype(np.float32))
        img_r.append(b.reshape(-1, 1, 2).astype(np.float32))
    mono = []
    for imgs in (img_l, img_r):
        rms, K, D, _, _ = cv2.calibrateCamera(
            obj, imgs, image_size, None, None, flags=_flags(fix_k3), criteria=_CRITERIA
        )
        mono.append((rms, K, D))
    (rms_l, K1, D1), (rms_r, K2, D2) = mono
    R0, T0 = np.eye(3), np.zeros((3, 1))
    # stereoCalibrate overwrites the K, D it is given: pass copies.
    res = cv2.stereoCalibrateExtended(
        obj,
        img_l,
        img_r,
        K1.copy(),
        D1.copy(),
        K2.copy(),
        D2.copy(),
        image_size,
        R0.copy(),
        T0.copy(),
        flags=cv2.CALIB_FIX_INTRINSIC,
        criteria=_CRITERIA,
    )
    if joint:
        res = cv2.stereoCalibrateExtended(
            obj,
            img_l,
            img_r,
            res[1].copy(),
            res[2].copy(),
            res[3].copy(),
            res[4].copy(),
            image_size,
            res[5].copy(),
            res[6].copy(),
            flags=cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_USE_EXTRINSIC_GUESS | _flags(fix_k3),
            criteria=_CRITERIA,
        )
    rms, K1, D1, K2, D2, R, T = res[:7]
    rvecs, tvecs, per_view = res[9], res[10], res[11]
    calib = StereoCalibration(
        K1=K1,
        D1=D1.reshape(-1),
        K2=K2,
        D2=D2.reshape(-1),
        R=R,
        T=T.reshape(3),
        image_size=(int(image_size[0]), int(image_size[1])),
        rms_px=float(rms),
    )
    return (
        calib,
        np.asarray(per_view).reshape(-1, 2),
        (float(rms_l), float(rms_r)),
        [np.asarray(rvecs), np.asarray(tvecs)],
    )


def _residuals(
    calib: StereoCalibration, views: Sequence[_View], rvecs: np.ndarray, tvecs: np.ndarray
) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for v, rv, tv in zip(views, rvecs, tvecs, strict=True):
        o, a, b = _common(v)
        pl, _ = cv2.projectPoints(o, rv, tv, calib.K1, calib.D1)
        Rl, _ = cv2.Rodrigues(rv)
        rr, _ = cv2.Rodrigues(calib.R @ Rl)
        tr = calib.R @ np.asarray(tv).reshape(3) + calib.T
        pr, _ = cv2.projectPoints(o, rr, tr, calib.K2, calib.D2)
        out.append((pl.reshape(-1, 2) - a, pr.reshape(-1, 2) - b))
    return out


def detect_views(
    pairs: Sequence[tuple[np.ndarray, np.ndarray]],
    spec: BoardSpec,
    names: Sequence[str] | None = None,
    progress: Callable[[int], None] | None = None,
) -> tuple[list[_View], list[dict[str, str]], tuple[int, int]]:
    """Detect the board in every pair; returns (usable views, unusable views, image size).
    ``progress(i)`` is called after pair i (for a progress bar).

    Raises:
        CalibrationError: no pairs, or the pairs' images differ in size.
    """
    if not pairs:
        raise CalibrationError("no image pairs given; need at least one")
    names = list(names) if names is not None else [f"view{i:03d}" for i in range(len(pairs))]
    if len(names) != len(pairs):
        raise CalibrationError(f"{len(names)} names for {len(pairs)} pairs")
    detector = BoardDetector(spec)
    size = pairs[0][0].shape[1], pairs[0][0].shape[0]
    views, dropped = [], []
    for i, (name, (left, right)) in enumerate(zip(names, pairs, strict=True)):
        if progress is not None and i:
            progress(i - 1)
        for side, img in (("left", left), ("right", right)):
            if (img.shape[1], img.shape[0]) != size:
                raise CalibrationError(
                    f"{name} {side} image is {img.shape[1]}x{img.shape[0]}; "
                    f"the first view is {size[0]}x{size[1]}: all images must match"
                )
        dl, dr = detector.detect(left), detector.detect(right)
        if dl is None or dr is None:
            missing = " and ".join(s for s, d in (("left", dl), ("right", dr)) if d is None)
            dropped.append({"name": name, "reason": f"board not found in {missing}"})
            continue
        v = _View(name, dl, dr)
        n = len(_common(v)[0])
        if n < MIN_CORNERS:
            dropped.append(
                {"name": name, "reason": f"{n} corners seen by both; need {MIN_CORNERS}"}
            )
            continue
        views.append(v)
    if progress is not None:
        progress(len(pairs) - 1)
    return views, dropped, size


def calibrate_stereo(
    pairs: Sequence[tuple[np.ndarray, np.ndarray]],
    spec: BoardSpec,
    *,
    names: Sequence[str] | None = None,
    min_views: int = 6,
    outlier_factor: float = 3.0,
    joint_refine: bool = True,
    fix_k3: bool = True,
    half_split: bool = True,
    min_outlier_px: float = 0.15,
    progress: Callable[[int], None] | None = None,
) -> CalibrationReport:
    """Calibrate a stereo pair from views of ``spec``.

    Args:
        pairs: (left, right) uint8 grayscale images of the board, same size.
        spec: the board.
        names: one name per pair for reports (default ``view000`` ...).
        min_views: fewest usable views accepted, ≥ 3.
        outlier_factor: a view is dropped when its RMS exceeds the median view RMS by
            more than this many robust standard deviations (and by 50 %), > 0.
        joint_refine: after the fixed-intrinsics stereo step, refine everything jointly.
        fix_k3: keep k3 = 0 (a 4-coefficient lens model is enough below ~70° FOV and
            extrapolates better to the image corners).
        half_split: also calibrate the even and the odd views and report the difference.
        min_outlier_px: views at or below this RMS (px) are never dropped as outliers.
        progress: called with each pair's index once its board detection is done.
    Raises:
        CalibrationError: fewer than ``min_views`` usable views (the message says how
            many were usable and why the others were not).
    """
    if min_views < 3:
        raise ValueError(f"min_views={min_views}: allowed ≥ 3")
    if not outlier_factor > 0:
        raise ValueError(f"outlier_factor={outlier_factor}: allowed > 0")
    views, dropped, size = detect_views(pairs, spec, names, progress)

    def need(kept: int) -> None:
        if kept < min_views:
            why = "; ".join(f"{d['name']}: {d['reason']}" for d in dropped[:5])
            more = f" (+{len(dropped) - 5} more)" if len(dropped) > 5 else ""
            raise CalibrationError(
                f"{spec.kind} board usable in {kept} of {len(pairs)} views; at least "
                f"{min_views} needed" + (f" — {why}{more}" if why else "")
            )

    need(len(views))
    calib, per_view, mono, (rv, tv) = _calibrate_views(
        views, size, fix_k3=fix_k3, joint=joint_refine
    )
    # Drop the single worst view while it is an outlier, then recalibrate: one bad view
    # inflates the errors of the others, so dropping every view over the limit at once
    # would throw good views away.
    max_drops = len(views) // 3
    while True:
        worst = per_view.max(axis=1)
        med = float(np.median(worst))
        mad = float(np.median(np.abs(worst - med))) * 1.4826
        # relative test, with a floor so that uniformly excellent views are all kept
        limit = max(med + outlier_factor * mad, 1.5 * med, min_outlier_px)
        i = int(np.argmax(worst))
        if worst[i] <= limit or max_drops == 0:
            break
        max_drops -= 1
        dropped.append(
            {"name": views[i].name, "reason": f"outlier: {worst[i]:.3f} px > {limit:.3f} px"}
        )
        views = views[:i] + views[i + 1 :]
        need(len(views))
        calib, per_view, mono, (rv, tv) = _calibrate_views(
            views, size, fix_k3=fix_k3, joint=joint_refine
        )
    split: dict[str, float] = {}
    if half_split and len(views) >= 2 * max(3, min_views // 2):
        a, _, _, _ = _calibrate_views(views[0::2], size, fix_k3=fix_k3, joint=joint_refine)
        b, _, _, _ = _calibrate_views(views[1::2], size, fix_k3=fix_k3, joint=joint_refine)
        for side, Ka, Kb in (("left", a.K1, b.K1), ("right", a.K2, b.K2)):
            split[f"fx_{side}_rel"] = abs(Ka[0, 0] - Kb[0, 0]) / Ka[0, 0]
            split[f"fy_{side}_rel"] = abs(Ka[1, 1] - Kb[1, 1]) / Ka[1, 1]
            split[f"cx_{side}_px"] = abs(Ka[0, 2] - Kb[0, 2])
            split[f"cy_{side}_px"] = abs(Ka[1, 2] - Kb[1, 2])
        split["baseline_rel"] = abs(a.baseline_m - b.baseline_m) / a.baseline_m
        split["views_per_half"] = float(len(views) // 2)
    calib.info["board"] = _board_text(spec)
    calib.info["views"] = str(len(views))
    return CalibrationReport(
        calibration=calib,
        per_view_rms_px=per_view.tolist(),
        view_names=[v.name for v in views],
        dropped_views=dropped,
        half_split={k: float(v) for k, v in split.items()},
        residuals=_residuals(calib, views, rv, tv),
        mono_rms_px=mono,
    )


def _board_text(spec: BoardSpec) -> str:
    extra = f" marker={spec.marker_m} {spec.dictionary}" if spec.kind == "charuco" else ""
    return f"{spec.kind} {spec.cols}x{spec.rows} square={spec.square_m}{extra}"


# --- registration of the task frame ---------------------------------------------------
def register_from_points(
    calib: StereoCalibration, p_cam: np.ndarray, p_task: np.ndarray
) -> StereoCalibration:
    """Set the camera→task transform from points known in both frames.

    Args:
        calib: the calibration to register (modified and returned).
        p_cam: points in the left camera frame (N, 3), m, e.g. the triangulated marker.
        p_task: the same points in the task frame, (N, 2) in the cable plane or (N, 3), m.
    Raises:
        ValueError: fewer than 3 points, collinear points, or mismatched counts.
    """
    pt = np.asarray(p_task, float)
    if pt.ndim == 2 and pt.shape[1] == 2:
        pt = np.column_stack([pt, np.zeros(len(pt))])
    R, t, rms = rigid_fit(p_cam, pt)
    calib.R_task_cam, calib.t_task_cam, calib.registration_rms_m = R, t, rms
    return calib


def register_from_board(
    calib: StereoCalibration,
    left: np.ndarray,
    right: np.ndarray,
    spec: BoardSpec,
    R_task_board: np.ndarray,
    t_task_board: np.ndarray,
) -> StereoCalibration:
    """Register the task frame from one stereo view of a board laid in the cable plane.

    The board's corners are triangulated and fitted rigidly to their task
    coordinates ``R_task_board @ p_board + t_task_board``.

    Raises:
        CalibrationError: the board is not seen by both cameras with ≥ MIN_CORNERS corners.
    """
    det = BoardDetector(spec)
    dl, dr = det.detect(left), det.detect(right)
    if dl is None or dr is None:
        raise CalibrationError(
            "registration board not found in "
            + " and ".join(s for s, d in (("left", dl), ("right", dr)) if d is None)
        )
    o, a, b = _common(_View("registration", dl, dr))
    if len(o) < MIN_CORNERS:
        raise CalibrationError(
            f"registration board: {len(o)} corners seen by both cameras; need {MIN_CORNERS}"
        )
    p_cam, _ = calib.triangulate_px(a, b)
    p_task = o.astype(float) @ np.asarray(R_task_board, float).T + np.asarray(t_task_board)
    return register_from_points(calib, p_cam, p_task)


def plane_board_pose(origin_xy_m: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a board laid in the cable plane facing the cameras: its top-left pattern
    corner at task (x, y) = ``origin_xy_m``, board x along task x, board y along task −y."""
    x, y = float(origin_xy_m[0]), float(origin_xy_m[1])
    return np.diag([1.0, -1.0, -1.0]), np.array([x, y, 0.0])


# --- file I/O ---------------------------------------------------------------------------
#: The matrices of a file and their shapes (None: a distortion vector of any allowed length).
_MATRICES: dict[str, tuple[int, ...] | None] = {
    "K1": (3, 3),
    "D1": None,
    "K2": (3, 3),
    "D2": None,
    "R": (3, 3),
    "T": (3,),
}


def save(path: str | os.PathLike[str], calib: StereoCalibration) -> None:
    """Write ``calib`` as OpenCV FileStorage YAML (schema :data:`SCHEMA` v1)."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    if not fs.isOpened():
        raise CalibrationFileError(f"cannot write calibration file {path}")
    try:
        fs.write("schema", SCHEMA)
        fs.write("schema_version", SCHEMA_VERSION)
        fs.write("image_width", int(calib.image_size[0]))
        fs.write("image_height", int(calib.image_size[1]))
        for name in _MATRICES:
            fs.write(
                name,
                np.asarray(getattr(calib, name), float).reshape(
                    (3, 3) if _MATRICES[name] == (3, 3) else (-1, 1)
                ),
            )
        fs.write("rms_px", float(calib.rms_px))
        if calib.registered:
            fs.write("R_task_cam", np.asarray(calib.R_task_cam, float))
            fs.write("t_task_cam", np.asarray(calib.t_task_cam, float).reshape(3, 1))
            fs.write("registration_rms_m", float(calib.registration_rms_m))
        for k, v in calib.info.items():
            fs.write(f"info_{k}", str(v))
    finally:
        fs.release()


def load(
    path: str | os.PathLike[str], image_size: tuple[int, int] | None = None
) -> StereoCalibration:
    """Read a calibration written by :func:`save`.

    Args:
        path: the YAML file.
        image_size: when given, the (width, height) the cameras deliver; a calibration
            made at another size is refused.
    Raises:
        CalibrationFileError: missing or unparsable file, wrong schema or version, a
            matrix missing or of the wrong shape, or an image size that does not match.
    """
    p = Path(path)
    if not p.is_file():
        raise CalibrationFileError(f"calibration file {p} does not exist")
    try:
        fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError) as exc:
        # OpenCV's parser raises cv2.error, or SystemError from the binding, on bad syntax
        raise CalibrationFileError(f"calibration file {p} is not FileStorage YAML") from exc
    if not fs.isOpened():
        raise CalibrationFileError(f"calibration file {p} cannot be opened")
    try:
        schema = fs.getNode("schema").string()
        if schema != SCHEMA:
            raise CalibrationFileError(
                f"calibration file {p}: schema {schema!r}; expected {SCHEMA!r}"
            )
        version = int(fs.getNode("schema_version").real())
        if version != SCHEMA_VERSION:
            raise CalibrationFileError(
                f"calibration file {p}: schema_version {version}; this build reads {SCHEMA_VERSION}"
            )
        size = (int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real()))
        if min(size) <= 0:
            raise CalibrationFileError(f"calibration file {p}: image size {size} invalid")
        mats: dict[str, np.ndarray] = {}
        for name, shape in _MATRICES.items():
            m = fs.getNode(name).mat()
            if m is None:
                raise CalibrationFileError(f"calibration file {p}: matrix {name} missing")
            m = np.asarray(m, float)
            if shape is None:
                m = m.reshape(-1)
                if m.size not in (4, 5, 8, 12, 14):
                    raise CalibrationFileError(
                        f"calibration file {p}: {name} has {m.size} coefficients; "
                        "allowed 4, 5, 8, 12 or 14"
                    )
            else:
                if m.size != math.prod(shape):
                    raise CalibrationFileError(
                        f"calibration file {p}: {name} has shape {m.shape}; expected {shape}"
                    )
                m = m.reshape(shape)
            if not np.all(np.isfinite(m)):
                raise CalibrationFileError(f"calibration file {p}: {name} is not finite")
            mats[name] = m
        calib = StereoCalibration(
            K1=mats["K1"],
            D1=mats["D1"],
            K2=mats["K2"],
            D2=mats["D2"],
            R=mats["R"],
            T=mats["T"],
            image_size=size,
            rms_px=float(fs.getNode("rms_px").real()),
        )
        Rt = fs.getNode("R_task_cam").mat()
        tt = fs.getNode("t_task_cam").mat()
        if Rt is not None and tt is not None:
            calib.R_task_cam = np.asarray(Rt, float).reshape(3, 3)
            calib.t_task_cam = np.asarray(tt, float).reshape(3)
            calib.registration_rms_m = float(fs.getNode("registration_rms_m").real())
        for key in fs.root().keys():
            if key.startswith("info_"):
                calib.info[key[5:]] = fs.getNode(key).string()
    finally:
        fs.release()
    if image_size is not None and tuple(image_size) != size:
        raise CalibrationFileError(
            f"calibration file {p} is for {size[0]}x{size[1]} images; the cameras deliver "
            f"{image_size[0]}x{image_size[1]}: recalibrate at that size"
        )
    return calib


#: ROS ``distortion_model`` for each OpenCV coefficient count it has a name for (4 is
#: written as plumb_bob's 5 with k3 = 0, the same lens)
ROS_MODEL_FOR_COUNT = {4: "plumb_bob", 5: "plumb_bob", 8: "rational_polynomial"}


def ros_distortion_model(D: np.ndarray) -> str:
    """The ROS ``distortion_model`` naming OpenCV coefficients ``D``.

    Raises:
        CalibrationFileError: a count ROS has no model for (12: thin prism, 14: tilted).
    """
    n = int(np.asarray(D).size)
    if n not in ROS_MODEL_FOR_COUNT:
        raise CalibrationFileError(
            f"{n} distortion coefficients (OpenCV's thin-prism/tilted model) have no ROS "
            f"distortion_model; ROS knows 5 (plumb_bob) or 8 (rational_polynomial)")
    return ROS_MODEL_FOR_COUNT[n]


def save_ros_camera_info(
    directory: str | os.PathLike[str],
    calib: StereoCalibration,
    names: tuple[str, str] = ("left", "right"),
) -> list[Path]:
    """Write ROS ``camera_info`` YAML files (with stereo rectification) for both cameras,
    each with the ``distortion_model`` of the coefficients it stores
    (:func:`ros_distortion_model`).

    Raises:
        CalibrationFileError: coefficients ROS has no model for (12 or 14).
    """
    import yaml

    models = (ros_distortion_model(calib.D1), ros_distortion_model(calib.D2))
    out_dir = Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    R1, R2, P1, P2, _, _, _ = cv2.stereoRectify(
        calib.K1,
        calib.D1,
        calib.K2,
        calib.D2,
        calib.image_size,
        calib.R,
        calib.T.reshape(3, 1),
        alpha=0,
    )
    paths = []
    for name, K, D, Rr, P, model in (
        (names[0], calib.K1, calib.D1, R1, P1, models[0]),
        (names[1], calib.K2, calib.D2, R2, P2, models[1]),
    ):
        D = np.asarray(D, float).reshape(-1)
        if D.size == 4:  # plumb_bob carries k3: the same lens with k3 = 0
            D = np.append(D, 0.0)
        doc = {
            "image_width": int(calib.image_size[0]),
            "image_height": int(calib.image_size[1]),
            "camera_name": name,
            "camera_matrix": {"rows": 3, "cols": 3, "data": K.reshape(-1).tolist()},
            "distortion_model": model,
            "distortion_coefficients": {
                "rows": 1,
                "cols": int(D.size),
                "data": D.reshape(-1).tolist(),
            },
            "rectification_matrix": {"rows": 3, "cols": 3, "data": Rr.reshape(-1).tolist()},
            "projection_matrix": {"rows": 3, "cols": 4, "data": P.reshape(-1).tolist()},
        }
        path = out_dir / f"{name}.yaml"
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        paths.append(path)
    return paths


def plot_residuals(path: str | os.PathLike[str], report: CalibrationReport) -> None:
    """Residual plot PNG: per-view RMS bars and the residual vectors of both cameras
    (a :class:`matplotlib.figure.Figure` of its own: no pyplot state, no backend switched)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 4.2))
    axes = fig.subplots(1, 3)
    pv = np.asarray(report.per_view_rms_px).reshape(-1, 2)
    idx = np.arange(len(pv))
    axes[0].bar(idx - 0.2, pv[:, 0], 0.4, label="left")
    axes[0].bar(idx + 0.2, pv[:, 1], 0.4, label="right")
    axes[0].set_xlabel("view")
    axes[0].set_ylabel("RMS reprojection error (px)")
    axes[0].set_title(f"per view (overall {report.calibration.rms_px:.3f} px)")
    axes[0].legend()
    for ax, side in ((axes[1], 0), (axes[2], 1)):
        res = (
            np.concatenate([r[side] for r in report.residuals])
            if report.residuals
            else np.zeros((0, 2))
        )
        ax.scatter(res[:, 0], res[:, 1], s=3, alpha=0.5)
        ax.set_aspect("equal")
        ax.set_xlabel("du (px)")
        ax.set_ylabel("dv (px)")
        ax.set_title(f"{('left', 'right')[side]} residuals")
    fig.tight_layout()
    fig.savefig(str(path), dpi=80)
