"""Tracker benchmark: stereo pairs per second in tracking mode (window) against
full-frame acquisition, and the centroid error on rendered frames.

Rendering is excluded from the timed part: the frames are rendered first, then the
tracker processes them as it would camera frames.
"""

from __future__ import annotations

import time

import numpy as np

from sim_backend.camera import SimStereoRig
from vision.calibration import StereoCalibration
from vision.marker import MarkerParams, centroid_in_window
from vision.tracker import StereoTracker


def _truth_calibration(rig: SimStereoRig) -> StereoCalibration:
    t = rig.truth
    return StereoCalibration(
        t.K1, t.D1, t.K2, t.D2, t.R, t.T, t.image_size, 0.0, t.R_task_cam, t.t_task_cam
    )


def run(quick: bool) -> dict[str, float]:
    """Measure the tracker at 1280×720 on rendered frames.

    Returns:
        ``pairs_per_s`` (tracking mode: window centroid, undistortion, triangulation),
        ``acquire_ms_per_pair`` (full-frame search of both images, the baseline),
        ``acquire_pairs_per_s``, ``centroid_error_px`` (RMS, window centroid against the
        projected disc centre), ``centroid_error_max_px``, ``position_error_mm``
        (RMS in the plane with the true calibration), ``render_ms_per_pair`` and
        ``lockstep_s_per_20s_run`` (the simulated camera cost of a 20 s run at 100 Hz).
    """
    n = 150 if quick else 1000
    rig = SimStereoRig()
    calib = _truth_calibration(rig)
    t = np.arange(n) / 100.0
    # a Lissajous path over the experiments' workspace at up to ~0.6 m/s
    path = np.column_stack(
        [1.1 + 0.5 * np.sin(2 * np.pi * 0.2 * t), 0.9 + 0.4 * np.sin(2 * np.pi * 0.3 * t)]
    )
    # Frames are rendered one at a time (untimed) and only the processing is timed, so
    # the benchmark holds two images, not n.
    tracker = StereoTracker(calib)
    params = MarkerParams()
    render_s = track_s = 0.0
    modes, errs, pos = [], [], []
    for k in range(n):
        t0 = time.perf_counter()
        frame = rig.render(path[k], frame=k)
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
        frame = rig.render(path[k], frame=k)
        tracker.reset()
        t0 = time.perf_counter()
        tracker.process(*frame, t_capture=t[k])
        acquire_s += time.perf_counter() - t0
    errs_a = np.array(errs)
    pos_a = np.array(pos)
    return {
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


if __name__ == "__main__":  # pragma: no cover
    import json

    print(json.dumps(run(quick=False), indent=2))
