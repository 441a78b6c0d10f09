"""Marker detection, tracking and triangulation on rendered frames."""

from __future__ import annotations

import numpy as np
import pytest

from sim_backend.camera import FRAME_HEIGHT_M, FRAME_WIDTH_M, SimStereoRig
from tests.vision.conftest import truth_calibration
from vision import calibration as vc
from vision.marker import MarkerParams, centroid_in_window, find_full_frame
from vision.tracker import StereoTracker


def _workspace_grid(margin_m: float = 0.03) -> np.ndarray:
    xs = np.linspace(margin_m, FRAME_WIDTH_M - margin_m, 15)
    ys = np.linspace(margin_m, FRAME_HEIGHT_M - margin_m, 12)
    return np.array([(x, y) for x in xs for y in ys])


def test_window_centroid_error_on_rendered_frames(rig) -> None:
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(0.05, 2.11, 150), rng.uniform(0.05, 1.75, 150)])
    errs = []
    for i, p in enumerate(pts):
        left, right = rig.render(p, frame=i)
        truth = rig.marker_pixels(p)
        for img, uv in ((left, truth[0]), (right, truth[1])):
            found = centroid_in_window(img, uv + rng.uniform(-4, 4, 2), MarkerParams())
            assert found is not None
            errs.append(found[0] - uv)
    errs = np.array(errs)
    # measured 0.006 px RMS; 0.02–0.03 px is the usual figure for this method
    assert np.sqrt(np.mean(errs**2)) < 0.03
    assert np.abs(errs).max() < 0.1


def test_full_frame_acquisition_finds_the_marker(rig) -> None:
    p = (0.2, 1.6)
    left, _ = rig.render(p, frame=3)
    found = find_full_frame(left, MarkerParams())
    assert found is not None
    assert np.linalg.norm(found[0] - rig.marker_pixels(p)[0]) < 0.05
    assert find_full_frame(np.full((720, 1280), 16, np.uint8), MarkerParams()) is None


def test_window_rejects_absent_or_cut_marker(rig) -> None:
    left, _ = rig.render((1.0, 0.9), frame=0)
    uv = rig.marker_pixels((1.0, 0.9))[0]
    params = MarkerParams(window_px=16)
    assert centroid_in_window(left, uv + [40, 0], params) is None  # nothing in the window
    assert centroid_in_window(left, uv + [9, 0], params) is None  # blob cut by the edge
    assert centroid_in_window(left, uv, params) is not None


def test_marker_params_validation() -> None:
    with pytest.raises(ValueError, match=r"window_px=4: allowed \[8, 256\] px"):
        MarkerParams(window_px=4)
    with pytest.raises(ValueError, match="threshold_dn=0"):
        MarkerParams(threshold_dn=0)


def _errors(rig: SimStereoRig, calib: vc.StereoCalibration) -> tuple[np.ndarray, np.ndarray]:
    tracker = StereoTracker(calib)
    err, z = [], []
    for i, p in enumerate(_workspace_grid()):
        left, right = rig.render(p, frame=1000 + i)
        tracker.reset()
        res = tracker.process(left, right, 0.01 * i)
        assert res.ok and res.mode == "acquire", p
        err.append(np.linalg.norm(res.x - p))
        z.append(res.z_m)
    return np.array(err), np.array(z)


def test_triangulation_whole_frame_with_cli_calibration(rig, cli_charuco) -> None:
    """Item 2: calibration made by `paradapt calibrate`, 180 points over 2.16 × 1.8 m."""
    calib = vc.load(cli_charuco.yaml, image_size=rig.image_size)
    err, z = _errors(rig, calib)
    assert np.sqrt(np.mean(err**2)) <= 1e-3
    assert err.max() <= 3e-3
    assert np.abs(z).max() < 5e-3


def test_triangulation_with_chessboard_calibration(rig, cli_chessboard) -> None:
    err, _ = _errors(rig, vc.load(cli_chessboard.yaml))
    assert np.sqrt(np.mean(err**2)) <= 1e-3 and err.max() <= 3e-3


def test_triangulation_with_true_calibration_is_tighter(rig) -> None:
    err, z = _errors(rig, truth_calibration(rig))
    assert np.sqrt(np.mean(err**2)) < 1e-4
    assert np.abs(z).max() < 1e-3


def test_acquire_track_dropout_reacquire(rig) -> None:
    tracker = StereoTracker(truth_calibration(rig))
    path = [(1.0 + 0.004 * k, 0.9 + 0.002 * k) for k in range(8)]
    modes, oks = [], []
    for k, p in enumerate(path):
        imgs = rig.render(p, frame=k)
        if k == 4:
            imgs = None  # a lost frame pair
        res = tracker.process(*(imgs or (None, None)), t_capture=0.01 * k)
        modes.append(res.mode)
        oks.append(res.ok)
        if res.ok:
            assert np.linalg.norm(res.x - p) < 3e-4
        assert res.seq == k
        assert res.reacquired == (k == 5)
    assert modes == ["acquire", "track", "track", "track", "track", "acquire", "track", "track"]
    assert oks == [True, True, True, True, False, True, True, True]
    assert tracker.dropouts == 1 and tracker.reacquisitions == 1


def test_jump_out_of_window_reacquires_in_same_pair(rig) -> None:
    tracker = StereoTracker(truth_calibration(rig))
    tracker.process(*rig.render((0.8, 0.8), frame=0), t_capture=0.0)
    res = tracker.process(*rig.render((1.5, 1.2), frame=1), t_capture=0.01)
    assert res.ok and res.mode == "acquire"
    assert np.linalg.norm(res.x - (1.5, 1.2)) < 3e-4
    assert tracker.process(*rig.render((1.5, 1.2), frame=2), t_capture=0.02).mode == "track"


def test_marker_outside_view_is_a_dropout(rig) -> None:
    tracker = StereoTracker(truth_calibration(rig))
    res = tracker.process(*rig.render((5.0, 0.9), frame=0), t_capture=0.0)
    assert not res.ok and res.dropout and np.all(np.isnan(res.x))


def test_mismatched_pair_is_rejected_by_ray_gap(rig) -> None:
    tracker = StereoTracker(truth_calibration(rig))
    left, _ = rig.render((0.6, 0.6), frame=0)
    _, right = rig.render((0.6, 1.0), frame=0)
    res = tracker.process(left, right, 0.0)
    assert not res.ok and res.dropout and res.ray_gap_m > 0.01


def test_tracker_argument_validation(rig) -> None:
    with pytest.raises(ValueError, match="max_ray_gap_m=0: allowed > 0 m"):
        StereoTracker(truth_calibration(rig), max_ray_gap_m=0)
