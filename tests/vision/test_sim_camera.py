"""The simulated stereo rig: geometry truth, deterministic rendering, options, refusals."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sim_backend.camera import FRAME_HEIGHT_M, FRAME_WIDTH_M, SimStereoRig
from vision.boards import BoardSpec


def test_truth_is_consistent_with_opencv_projection(rig) -> None:
    t = rig.truth
    pts = np.array([[0.1, 0.2, 0.0], [2.0, 1.7, 0.0], [1.1, 0.9, 0.3]])
    # task -> left camera through the inverse registration, then OpenCV's model
    p_left = (pts - t.t_task_cam) @ t.R_task_cam
    uv_l, _ = cv2.projectPoints(p_left, np.zeros(3), np.zeros(3), t.K1, t.D1)
    rvec, _ = cv2.Rodrigues(t.R)
    uv_r, _ = cv2.projectPoints(p_left, rvec, t.T, t.K2, t.D2)
    np.testing.assert_allclose(uv_l.reshape(-1, 2), rig.cameras[0].project(pts), atol=1e-9)
    np.testing.assert_allclose(uv_r.reshape(-1, 2), rig.cameras[1].project(pts), atol=1e-9)
    np.testing.assert_allclose(t.R_task_cam @ t.R_task_cam.T, np.eye(3), atol=1e-12)
    assert t.baseline_m == pytest.approx(0.4)
    assert t.image_size == (1280, 720)
    assert np.all(t.D1[:2] != 0)  # the lenses do distort


def test_truth_calibration_carries_the_true_parameters(rig) -> None:
    t, c = rig.truth, rig.truth.calibration()
    for name in ("K1", "D1", "K2", "D2", "R", "T", "R_task_cam", "t_task_cam"):
        np.testing.assert_array_equal(getattr(c, name), getattr(t, name))
    assert c.image_size == t.image_size and c.rms_px == 0.0 and c.registered
    np.testing.assert_allclose(c.to_task(np.zeros((1, 3)))[0], t.t_task_cam)


def test_whole_frame_is_in_view_of_both_cameras(rig) -> None:
    corners = [(0, 0), (FRAME_WIDTH_M, 0), (0, FRAME_HEIGHT_M), (FRAME_WIDTH_M, FRAME_HEIGHT_M)]
    uv = np.array([rig.marker_pixels(c) for c in corners]).reshape(-1, 2)
    assert np.all(uv > 20) and np.all(uv[:, 0] < 1260) and np.all(uv[:, 1] < 700)


def test_render_is_deterministic_per_frame(rig) -> None:
    a = rig.render((1.0, 0.8), frame=5)
    b = rig.render((1.0, 0.8), frame=5)
    c = rig.render((1.0, 0.8), frame=6)
    assert a is not None and b is not None and c is not None
    assert a[0].dtype == np.uint8 and a[0].shape == (720, 1280)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])
    # the marker is bright where it should be, the background dark
    u, v = np.rint(rig.marker_pixels((1.0, 0.8))[0]).astype(int)
    assert a[0][v, u] > 200 and np.median(a[0]) < 30
    # 3-vector input in the plane renders the same as the 2-vector
    assert np.array_equal(rig.render((1.0, 0.8, 0.0), frame=5)[0], a[0])


def test_dropped_frames_and_blur_options() -> None:
    rig = SimStereoRig(drop_prob=0.3, blur_sigma_px=1.0, seed=4)
    results = [rig.render((1.0, 1.0), frame=k) for k in range(200)]
    dropped = sum(r is None for r in results)
    assert 40 < dropped < 80
    again = [rig.render((1.0, 1.0), frame=k) is None for k in range(200)]
    assert again == [r is None for r in results]
    img = next(r for r in results if r is not None)[0]
    sharp = SimStereoRig(seed=4).render((1.0, 1.0), frame=0)[0]
    assert img.max() < sharp.max()  # blur spreads the marker's light


def test_render_refuses_bad_positions_and_options(rig) -> None:
    with pytest.raises(ValueError, match="p_task=.*allowed a finite 2-vector"):
        rig.render([1.0, np.nan])
    with pytest.raises(ValueError, match="allowed a finite 2-vector"):
        rig.render([1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError, match=r"drop_prob=1.0: allowed \[0, 1\)"):
        SimStereoRig(drop_prob=1.0)
    with pytest.raises(ValueError, match=r"baseline_m=0.0: allowed \[0.05, 2.0\]"):
        SimStereoRig(baseline_m=0.0)
    with pytest.raises(ValueError, match="count=0: allowed 1..500"):
        rig.render_board_views(BoardSpec(), 0)
    with pytest.raises(ValueError, match="too large"):
        rig.random_board_pose(BoardSpec(cols=40, rows=40, square_m=0.2, marker_m=0.1,
                                        dictionary="DICT_4X4_1000"),
                              np.random.default_rng(0), tries=5)  # fmt: skip


def test_board_views_are_seen_by_both_cameras(board_views) -> None:
    for views in board_views.values():
        for left, right in views:
            assert left.shape == right.shape == (720, 1280)
            assert left.std() > 20 and right.std() > 20
