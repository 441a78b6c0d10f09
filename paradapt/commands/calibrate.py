"""``paradapt calibrate``: stereo calibration from image pairs or two live cameras.

Each camera is calibrated alone, then the pair with intrinsics fixed, then (unless
``--no-joint-refine``) jointly; outlier views are dropped and listed; a half-split
cross-check reports how far calibrations from the even and odd views disagree. The
task frame is registered from a board laid in the cable plane (``--register-board``)
or from marker images at known robot positions (``--register-points``).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from paradapt.cli import EXIT_FAULT, EXIT_OK, ConfigError
from vision.errors import VisionError as VisionErrorBase

if TYPE_CHECKING:  # vision is imported when the command runs, not when the CLI loads
    from vision.boards import BoardSpec
    from vision.calibration import CalibrationReport, StereoCalibration

DEFAULT_SIZE = {"charuco": (10, 7), "chessboard": (9, 6)}


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``calibrate`` sub-command."""
    p = subparsers.add_parser(
        "calibrate",
        help="calibrate the stereo camera and register the robot's task frame",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    src = p.add_argument_group("input (image pairs or live cameras)")
    src.add_argument("--left", metavar="GLOB", help="left images, paired in sorted order")
    src.add_argument("--right", metavar="GLOB", help="right images, paired in sorted order")
    src.add_argument("--cameras", metavar="L,R", help="capture live from two camera indices")
    src.add_argument(
        "--from",
        dest="from_file",
        metavar="FILE[,FILE]",
        help="no images: import an existing calibration (paradapt, OpenCV stereo "
        "M1/D1/M2/D2/R/T FileStorage, a ROS camera_info pair LEFT,RIGHT or directory, "
        "or a Kalibr camchain YAML), then register and write it like a new one",
    )
    src.add_argument(
        "--image-size",
        metavar="WxH",
        help="--from: the cameras' resolution, px (checked against the file; needed for "
        "OpenCV files that store none)",
    )
    src.add_argument("--views", type=int, default=20, help="views to capture live (default 20)")
    src.add_argument(
        "--grab",
        choices=("interval", "enter"),
        default="interval",
        help="live: grab a view every --interval seconds, or on each Enter key",
    )
    src.add_argument("--interval", type=float, default=2.0, help="live grab interval, s")
    src.add_argument("--width", type=int, default=1280, help="live resolution width, px")
    src.add_argument("--height", type=int, default=720, help="live resolution height, px")
    src.add_argument("--fps", type=float, default=100.0, help="live frame rate, Hz")
    src.add_argument("--exposure", type=float, default=None, help="live exposure (driver units)")
    src.add_argument("--save-views", metavar="DIR", help="live: save the grabbed pairs here")
    b = p.add_argument_group("board")
    b.add_argument("--board", choices=("charuco", "chessboard"), default="charuco")
    b.add_argument("--cols", type=int, help="charuco: squares across; chessboard: inner corners")
    b.add_argument("--rows", type=int, help="charuco: squares down; chessboard: inner corners")
    b.add_argument("--square", type=float, default=0.07, help="square side, m")
    b.add_argument("--marker", type=float, default=0.052, help="charuco marker side, m")
    b.add_argument("--dictionary", default="DICT_4X4_50", help="charuco ArUco dictionary")
    c = p.add_argument_group("calibration")
    c.add_argument("--min-views", type=int, default=6, help="fewest usable views (default 6)")
    c.add_argument("--outlier-factor", type=float, default=3.0, help="robust sigmas to drop")
    c.add_argument("--no-joint-refine", action="store_true", help="skip the joint refinement")
    c.add_argument("--free-k3", action="store_true", help="estimate k3 too (default fixed 0)")
    r = p.add_argument_group("task-frame registration")
    r.add_argument(
        "--register-board",
        nargs=2,
        metavar=("LEFT", "RIGHT"),
        help="a stereo pair of the same board laid in the cable plane",
    )
    r.add_argument(
        "--register-origin",
        metavar="X,Y",
        default="0,0",
        help="task position (m) of that board's top-left pattern corner",
    )
    r.add_argument(
        "--register-points",
        metavar="CSV",
        help="CSV with columns left,right,x_m,y_m: marker images at known task positions",
    )
    o = p.add_argument_group("output")
    o.add_argument("--out", metavar="FILE", help="calibration file (OpenCV FileStorage YAML)")
    o.add_argument("--json", metavar="FILE", help="JSON report")
    o.add_argument("--ros-dir", metavar="DIR", help="also write ROS camera_info files here")
    o.add_argument("--plot", metavar="PNG", help="residual plot")
    p.set_defaults(func=run)


def _board(args: argparse.Namespace) -> BoardSpec:
    from vision.boards import BoardSpec

    cols, rows = DEFAULT_SIZE[args.board]
    try:
        return BoardSpec(
            kind=args.board,
            cols=args.cols if args.cols is not None else cols,
            rows=args.rows if args.rows is not None else rows,
            square_m=args.square,
            marker_m=args.marker,
            dictionary=args.dictionary,
        )
    except ValueError as exc:
        raise ConfigError(f"--board: {exc}") from exc


def _xy(text: str, flag: str) -> tuple[float, float]:
    try:
        x, y = (float(v) for v in text.split(","))
    except ValueError as exc:
        raise ConfigError(f"{flag} {text!r}: expected X,Y in metres") from exc
    return x, y


def _load_pairs(args: argparse.Namespace) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[str]]:
    from vision.sources import pair_globs, read_gray

    if args.cameras:
        return _capture_live(args)
    if not args.left or not args.right:
        raise ConfigError("give --left GLOB and --right GLOB, or --cameras L,R")
    pairs, names = [], []
    for lp, rp in pair_globs(args.left, args.right):
        left, right = read_gray(lp), read_gray(rp)
        pairs.append((left, right))
        names.append(Path(lp).name)
    return pairs, names


def _capture_live(
    args: argparse.Namespace,
) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[str]]:
    import cv2  # OpenCV only when this command runs (not when the CLI loads)

    from vision.sources import CameraPairSource

    try:
        left, right = (int(v) for v in args.cameras.split(","))
    except ValueError as exc:
        raise ConfigError(f"--cameras {args.cameras!r}: expected two indices L,R") from exc
    if not 1 <= args.views <= 500:
        raise ConfigError(f"--views {args.views}: allowed 1..500")
    if not args.interval > 0:
        raise ConfigError(f"--interval {args.interval}: allowed > 0 s")
    src = CameraPairSource(left, right, args.width, args.height, args.fps, args.exposure)
    src.open()
    pairs: list[tuple[np.ndarray, np.ndarray]] = []
    names: list[str] = []
    save = Path(args.save_views) if args.save_views else None
    from paradapt.progress import bar

    pb = bar(args.views, "grabbing views", unit="view")
    if save:
        save.mkdir(parents=True, exist_ok=True)
    try:
        next_t = time.monotonic() + args.interval
        while len(pairs) < args.views:
            if args.grab == "enter":
                input(f"view {len(pairs) + 1}/{args.views}: place the board, press Enter ")
            fp = src.read()
            if fp is None:
                raise ConfigError("cameras stopped delivering frames")
            if args.grab == "interval" and time.monotonic() < next_t:
                continue
            next_t = time.monotonic() + args.interval
            pairs.append((fp.left, fp.right))
            names.append(f"live{len(pairs):03d}")
            pb.update(1)
            if pb.disable:  # no terminal: a plain line per view instead of the bar
                print(f"grabbed view {len(pairs)}/{args.views}", file=sys.stderr)
            if save:
                cv2.imwrite(str(save / f"left_{len(pairs):03d}.png"), fp.left)
                cv2.imwrite(str(save / f"right_{len(pairs):03d}.png"), fp.right)
    finally:
        pb.close()
        src.close()
    return pairs, names


def _register_points(calib: StereoCalibration, path: str) -> None:
    from vision.calibration import register_from_points
    from vision.marker import MarkerParams, find_full_frame
    from vision.sources import read_gray

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"--register-points {path}: file does not exist")
    cam, task = [], []
    with p.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    for i, row in enumerate(rows, start=2):
        try:
            lp, rp, x, y = row["left"], row["right"], float(row["x_m"]), float(row["y_m"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(
                f"--register-points {path} line {i}: need columns left,right,x_m,y_m"
            ) from exc
        base = p.parent
        a = find_full_frame(read_gray(base / lp), MarkerParams())
        b = find_full_frame(read_gray(base / rp), MarkerParams())
        if a is None or b is None:
            raise ConfigError(f"--register-points {path} line {i}: marker not found")
        pc, _ = calib.triangulate_px(a[0], b[0])
        cam.append(pc[0])
        task.append((x, y, 0.0))
    if len(cam) < 3:
        raise ConfigError(f"--register-points {path}: {len(cam)} points; need at least 3")
    register_from_points(calib, np.array(cam), np.array(task))


def run(args: argparse.Namespace) -> int:
    """Handler of ``paradapt calibrate``."""
    from vision import calibration as vc
    from vision.errors import VisionError
    from vision.sources import read_gray

    spec = _board(args)
    if args.from_file:
        return _import(args, spec)
    if args.min_views < 3:
        raise ConfigError(f"--min-views {args.min_views}: allowed ≥ 3")
    if not args.outlier_factor > 0:
        raise ConfigError(f"--outlier-factor {args.outlier_factor}: allowed > 0")
    if not (args.out or args.json):
        raise ConfigError("give --out FILE and/or --json FILE: nothing would be saved")
    _check_outputs(args)
    try:
        pairs, names = _load_pairs(args)
        from paradapt.progress import bar

        with bar(len(pairs), "detecting the board", unit="pair") as pb:
            report = vc.calibrate_stereo(
                pairs,
                spec,
                names=names,
                min_views=args.min_views,
                outlier_factor=args.outlier_factor,
                joint_refine=not args.no_joint_refine,
                fix_k3=not args.free_k3,
                progress=lambda i: pb.update(1),
            )
        calib = report.calibration
        if args.register_board:
            origin = _xy(args.register_origin, "--register-origin")
            R, t = vc.plane_board_pose(origin)
            vc.register_from_board(
                calib,
                read_gray(args.register_board[0]),
                read_gray(args.register_board[1]),
                spec,
                R,
                t,
            )
        elif args.register_points:
            _register_points(calib, args.register_points)
    except (VisionError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(str(exc)) from exc
    _print_summary(report)
    return _write_outputs(args, calib, report)


def _check_inputs(spec: str) -> None:
    """Each file of ``--from`` through the project's reader (a regular UTF-8 file of at
    most :data:`vision.interop.MAX_CALIBRATION_BYTES`), before OpenCV or PyYAML sees it; a
    directory is a ROS pair's form, whose two files the importer checks."""
    from hal.yamlfile import YamlFileError, decode_text, read_bytes
    from vision.interop import MAX_CALIBRATION_BYTES

    parts = spec.split(",") if "," in spec and not Path(spec).exists() else [spec]
    for part in parts:
        p = Path(part)
        if p.is_dir() or not (p.exists() or p.is_symlink()):
            continue  # a ROS directory, or a missing file (the importer names it)
        try:
            decode_text(read_bytes(p, "calibration file", MAX_CALIBRATION_BYTES), p,
                        "calibration file")
        except YamlFileError as exc:
            raise ConfigError(str(exc)) from None


def _check_outputs(args: argparse.Namespace) -> None:
    """Every output path usable, before the (minutes-long) calibration starts."""
    from paradapt.rundir import RunDirError, check_out, check_output_file

    for flag, path in (("--out", args.out), ("--json", args.json), ("--plot", args.plot)):
        check_output_file(path, flag)
    for flag, path in (("--ros-dir", args.ros_dir), ("--save-views", args.save_views)):
        if path is not None:
            if not str(path).strip():
                raise RunDirError(f"{flag}: the directory name is empty")
            check_out(Path(path), overwrite=True, flag=flag)


def _write_outputs(args: argparse.Namespace, calib: StereoCalibration,
                   report: CalibrationReport) -> int:
    """Write the outputs; one that fails (full disk, a path gone) is rescued to the
    temporary directory and named, and the command exits 3 — the calibration is kept."""
    import shutil
    import tempfile

    from vision import calibration as vc

    failed = 0
    keep = Path(tempfile.mkdtemp(prefix="paradapt-calibration-"))
    vc.save(keep / "stereo.yaml", calib)  # a copy that survives a failed output
    (keep / "report.json").write_text(json.dumps(report.to_json(), indent=2))
    steps = []
    if args.out:
        steps.append(("--out", args.out, lambda: shutil.copyfile(keep / "stereo.yaml", args.out)))
    if args.json:
        steps.append(("--json", args.json,
                      lambda: shutil.copyfile(keep / "report.json", args.json)))
    if args.ros_dir:
        steps.append(("--ros-dir", args.ros_dir,
                      lambda: vc.save_ros_camera_info(args.ros_dir, calib)))
    if args.plot:
        steps.append(("--plot", args.plot, lambda: vc.plot_residuals(args.plot, report)))
    for flag, path, write in steps:
        try:
            write()
        except (OSError, VisionErrorBase) as exc:
            failed += 1
            print(f"paradapt calibrate: FAULT {flag} {path!r}: cannot write it "
                  f"({getattr(exc, 'strerror', None) or exc})", file=sys.stderr)
    if failed:
        print(f"paradapt calibrate: the calibration and its report are in {keep}",
              file=sys.stderr)
        return EXIT_FAULT
    shutil.rmtree(keep, ignore_errors=True)
    return EXIT_OK


def _image_size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise ConfigError(f"--image-size {text!r}: expected WIDTHxHEIGHT in px") from exc
    from vision.interop import IMAGE_SIDE_PX

    lo, hi = IMAGE_SIDE_PX
    if not (lo <= w <= hi and lo <= h <= hi):
        raise ConfigError(f"--image-size {text!r}: width and height allowed [{lo}, {hi}] px")
    return w, h


def _import(args: argparse.Namespace, spec: BoardSpec) -> int:
    """``--from``: read a calibration of any supported format, optionally register the
    task frame, and write it in the project's own format (and ROS, JSON)."""
    from vision import calibration as vc
    from vision.errors import VisionError
    from vision.interop import detect_format, load_calibration
    from vision.sources import read_gray

    if args.left or args.right or args.cameras:
        raise ConfigError("--from imports a calibration: give no --left/--right/--cameras")
    if args.plot:
        raise ConfigError("--plot needs calibration views; an imported calibration has none")
    if not (args.out or args.json or args.ros_dir):
        raise ConfigError("give --out FILE, --json FILE and/or --ros-dir DIR: nothing would "
                          "be saved")
    _check_outputs(args)
    _check_inputs(args.from_file)
    from paradapt.inputs import InputError, check_output_file

    try:  # an output that is one of the files read would be overwritten
        for flag, path in (("--out", args.out), ("--json", args.json)):
            if path:
                check_output_file(path, flag, inputs=args.from_file.split(","))
    except InputError as exc:
        raise ConfigError(str(exc)) from None
    try:
        calib = load_calibration(args.from_file, _image_size(args.image_size))
        if args.register_board:
            R, t = vc.plane_board_pose(_xy(args.register_origin, "--register-origin"))
            vc.register_from_board(calib, read_gray(args.register_board[0]),
                                   read_gray(args.register_board[1]), spec, R, t)
        elif args.register_points:
            _register_points(calib, args.register_points)
        if args.ros_dir:
            vc.save_ros_camera_info(args.ros_dir, calib)
    except (VisionError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(str(exc)) from exc
    if args.out:
        vc.save(args.out, calib)
    if args.json:
        Path(args.json).write_text(json.dumps(calib.summary(), indent=2))
    first = Path(args.from_file.split(",")[0])
    kind = "ros-camera-info" if first.is_dir() else detect_format(first)
    w, h = calib.image_size
    print(f"imported {kind} calibration {args.from_file}: {w}x{h} px, "
          f"baseline {calib.baseline_m * 1000:.2f} mm")
    if calib.registered:
        print(f"task frame registered, residual {calib.registration_rms_m * 1000:.2f} mm")
    return EXIT_OK


def _print_summary(report: CalibrationReport) -> None:
    c = report.calibration
    print(f"views used {len(report.view_names)}, dropped {len(report.dropped_views)}")
    for d in report.dropped_views:
        print(f"  dropped {d['name']}: {d['reason']}")
    print(
        f"stereo RMS {c.rms_px:.3f} px (mono {report.mono_rms_px[0]:.3f} / "
        f"{report.mono_rms_px[1]:.3f} px)"
    )
    for side, K in (("left", c.K1), ("right", c.K2)):
        print(
            f"{side:5s} f = ({K[0, 0]:.2f}, {K[1, 1]:.2f}) px, c = ({K[0, 2]:.2f}, "
            f"{K[1, 2]:.2f}) px"
        )
    print(f"baseline {c.baseline_m * 1000:.2f} mm")
    if report.half_split:
        hs = report.half_split
        print(
            f"half split: f differs {100 * max(hs['fx_left_rel'], hs['fx_right_rel']):.3f} %, "
            f"baseline {100 * hs['baseline_rel']:.3f} %"
        )
    if c.registered:
        print(f"task frame registered, residual {c.registration_rms_m * 1000:.2f} mm")
