"""Tracker benchmark: stereo pairs per second in tracking mode (window) against
full-frame acquisition, and the centroid error on rendered frames.

Rendering is excluded from the timed part: the frames are rendered first, then the
tracker processes them as it would camera frames.
"""

from __future__ import annotations

import time

import numpy as np

from sim_backend.camera import SimStereoRig
from vision.marker import MarkerParams, centroid_in_window
from vision.tracker import StereoTracker


def _render(rig: SimStereoRig, p_task: np.ndarray, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """The rendered pair; the benchmark rig drops no frames, so None is a setup error."""
    pair = rig.render(p_task, frame=frame)
    if pair is None:
        raise RuntimeError(f"frame {frame} dropped: the benchmark needs drop_prob = 0, not {rig.drop_prob}")
    return pair


def run(quick: bool) -> dict[str, float]:
    """Measure the tracker at 1280×720 on rendered frames.

    Returns:
        ``pairs_per_s`` (tracking mode: window centroid, undistortion, triangulation),
        ``acquire_ms_per_pair`` (full-frame search of both images, the baseline),
        ``acquire_pairs_per_s``, ``centroid_error_px`` (RMS, window centroid against the
        projected disc centre), ``centroid_error_max_px``, ``position_error_mm``
        (RMS in the plane with the true calibration), ``render_ms_per_pair`` and
        ``lockstep_s_per_20s_run`` (the simulated camera cost of a 20 s run at 100 Hz);
        unless ``quick``, also :func:`calibration_figures`.
    """
    n = 150 if quick else 1000
    rig = SimStereoRig()
    calib = rig.truth.calibration()
    t = np.arange(n) / 100.0
    # a Lissajous path over the experiments' workspace at up to ~0.6 m/s
    path = np.column_stack([1.1 + 0.5 * np.sin(2 * np.pi * 0.2 * t), 0.9 + 0.4 * np.sin(2 * np.pi * 0.3 * t)])
    # Frames are rendered one at a time (untimed) and only the processing is timed, so
    # the benchmark holds two images, not n.
    tracker = StereoTracker(calib)
    params = MarkerParams()
    render_s = track_s = 0.0
    modes, errs, pos = [], [], []
    for k in range(n):
        t0 = time.perf_counter()
        frame = _render(rig, path[k], k)
        t1 = time.perf_counter()
        res = tracker.process(*frame, t_capture=t[k])
        t2 = time.perf_counter()
        render_s += t1 - t0
        if k > 0:  # frame 0 is the acquisition
            track_s += t2 - t1
            modes.append(res.mode)
            if res.ok:
                pos.append(res.x - path[k])
        for img, uv in zip(frame, rig.marker_pixels(path[k]), strict=True):
            found = centroid_in_window(img, uv, params)
            if found is not None:
                errs.append(found[0] - uv)
    m = min(n, 60)
    acquire_s = 0.0
    for k in range(m):
        frame = _render(rig, path[k], k)
        tracker.reset()
        t0 = time.perf_counter()
        tracker.process(*frame, t_capture=t[k])
        acquire_s += time.perf_counter() - t0
    errs_a = np.array(errs)
    pos_a = np.array(pos)
    out = {
        "pairs_per_s": (n - 1) / track_s,
        "track_ms_per_pair": 1e3 * track_s / (n - 1),
        "track_mode_fraction": modes.count("track") / len(modes),
        "acquire_ms_per_pair": 1e3 * acquire_s / m,
        "acquire_pairs_per_s": m / acquire_s,
        "centroid_error_px": float(np.sqrt(np.mean(errs_a**2))),
        "centroid_error_max_px": float(np.abs(errs_a).max()),
        "position_error_mm": float(1e3 * np.sqrt(np.mean(np.sum(pos_a**2, axis=1)))),
        "render_ms_per_pair": 1e3 * render_s / n,
        "lockstep_s_per_20s_run": (render_s / n + track_s / (n - 1)) * 2000,
        "pairs": float(n),
        "image_width_px": 1280.0,
        "image_height_px": 720.0,
    }
    if not quick:
        out.update(calibration_figures(rig))
    return out


def calibration_figures(rig: SimStereoRig, views: int = 10) -> dict[str, float]:
    """Calibration and tracking as figures: calibrate from rendered views of each board (the
    same pipeline as ``paradapt calibrate``), register with a board in the plane, and
    triangulate a 15 × 12 grid over the whole 2.16 × 1.8 m frame."""
    from vision.boards import BoardSpec
    from vision.calibration import calibrate_stereo, plane_board_pose, register_from_board

    truth = rig.truth
    grid = np.array([(x, y) for x in np.linspace(0.03, 2.13, 15) for y in np.linspace(0.03, 1.77, 12)])
    out: dict[str, float] = {}
    boards = {"charuco": (BoardSpec(), 1), "chessboard": (BoardSpec("chessboard", 9, 6, 0.07), 2)}
    for name, (spec, seed) in boards.items():
        rep = calibrate_stereo(rig.render_board_views(spec, views, seed=seed), spec)
        cal = rep.calibration
        R, t = plane_board_pose((0.7, 1.3))
        register_from_board(cal, *rig.render_board(spec, R, t), spec, R, t)
        rel = [
            abs(K[i, j] - Kt[i, j]) / Kt[i, j]
            for K, Kt in ((cal.K1, truth.K1), (cal.K2, truth.K2))
            for i, j in ((0, 0), (1, 1), (0, 2), (1, 2))
        ]
        out[f"calib_{name}_rms_px"] = cal.rms_px
        out[f"calib_{name}_intrinsics_err_rel_max"] = float(max(rel))
        out[f"calib_{name}_baseline_err_rel"] = abs(cal.baseline_m - truth.baseline_m) / (truth.baseline_m)
        tracker = StereoTracker(cal)
        err = []
        for k, p in enumerate(grid):
            tracker.reset()
            res = tracker.process(*_render(rig, p, 5000 + k), t_capture=0.0)
            err.append(np.linalg.norm(res.x - p) if res.ok else np.inf)
        e = np.array(err)
        out[f"triangulation_{name}_rms_mm"] = float(1e3 * np.sqrt(np.mean(e**2)))
        out[f"triangulation_{name}_max_mm"] = float(1e3 * e.max())
    return out


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(run(quick=False), indent=2))
