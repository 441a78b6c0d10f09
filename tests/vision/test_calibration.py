"""Calibration from rendered views, file I/O, and refusals."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from paradapt.cli import EXIT_OK, EXIT_USAGE, main
from tests.vision.conftest import CHARUCO, truth_calibration
from vision import calibration as vc
from vision.boards import BoardDetector, BoardSpec
from vision.errors import CalibrationError, CalibrationFileError


def _check_against_truth(report: dict, rig) -> None:
    t = rig.truth
    for side, K in (("left", t.K1), ("right", t.K2)):
        est = np.array(report[side]["K"])
        for (i, j), name in (((0, 0), "fx"), ((1, 1), "fy"), ((0, 2), "cx"), ((1, 2), "cy")):
            rel = abs(est[i, j] - K[i, j]) / K[i, j]
            assert rel <= 0.005, f"{side} {name}: {est[i, j]:.3f} vs {K[i, j]:.3f} ({rel:.2%})"
        assert report[side]["image_size"] == [1280, 720]
    baseline = np.linalg.norm(report["T"])
    assert abs(baseline - t.baseline_m) / t.baseline_m <= 0.005
    assert report["rms_px"] <= 0.3
    R = np.array(report["R"])
    assert np.allclose(R, t.R, atol=2e-3)


@pytest.mark.slow  # the first use renders the session's board views (~8 s)
@pytest.mark.parametrize("board", ["charuco", "chessboard"])
def test_cli_recovers_rendered_rig(board, request, rig) -> None:
    cli = request.getfixturevalue(f"cli_{board}")
    assert cli.exit_status == EXIT_OK
    _check_against_truth(cli.report, rig)
    rep = cli.report
    assert len(rep["per_view_rms_px"]) == len(rep["views"])
    assert all(len(v) == 2 and v[0] < 0.3 and v[1] < 0.3 for v in rep["per_view_rms_px"])
    assert isinstance(rep["dropped_views"], list)
    hs = rep["half_split"]
    assert {"fx_left_rel", "cx_left_px", "fx_right_rel", "baseline_rel"} <= hs.keys()
    assert hs["fx_left_rel"] < 0.005 and hs["baseline_rel"] < 0.005
    assert cli.plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_registration_matches_rig(cli_charuco, rig) -> None:
    cal = vc.load(cli_charuco.yaml, image_size=(1280, 720))
    assert cal.registered
    t = rig.truth
    # rotation within 5 mrad, origin of the camera within 1 cm of the true pose
    assert np.linalg.norm(cal.R_task_cam - t.R_task_cam) < 5e-3
    assert np.linalg.norm(cal.t_task_cam - t.t_task_cam) < 0.01


def test_cli_ros_camera_info(cli_charuco) -> None:
    doc = yaml.safe_load((cli_charuco.ros_dir / "left.yaml").read_text())
    assert doc["image_width"] == 1280 and doc["image_height"] == 720
    assert doc["distortion_model"] == "plumb_bob"
    K = np.array(doc["camera_matrix"]["data"]).reshape(3, 3)
    assert np.allclose(K, cli_charuco.report["left"]["K"])
    assert len(doc["projection_matrix"]["data"]) == 12


def test_outlier_view_is_dropped_and_named(board_views) -> None:
    views = list(board_views["charuco"])
    # a pair whose right image belongs to another board pose is inconsistent with
    # the stereo geometry of every other view
    views[3] = (views[3][0], views[4][1])
    names = [f"v{i}" for i in range(len(views))]
    rep = vc.calibrate_stereo(views, CHARUCO, names=names, half_split=False)
    assert [d["name"] for d in rep.dropped_views] == ["v3"]
    assert rep.dropped_views[0]["reason"].startswith("outlier")
    assert "v3" not in rep.view_names
    assert rep.calibration.rms_px < 0.3


def test_too_few_views_says_how_many(board_views) -> None:
    views = board_views["charuco"][:3]
    blank = np.full((720, 1280), 90, np.uint8)
    views = [*views, (blank, blank)]
    with pytest.raises(CalibrationError) as exc:
        vc.calibrate_stereo(views, CHARUCO, min_views=6)
    msg = str(exc.value)
    assert "usable in 3 of 4 views; at least 6 needed" in msg
    assert "view003: board not found in left and right" in msg


def test_cli_too_few_views_exits_2(tmp_path, board_views, capsys) -> None:
    for i, (left, right) in enumerate(board_views["charuco"][:2]):
        cv2.imwrite(str(tmp_path / f"l{i}.png"), left)
        cv2.imwrite(str(tmp_path / f"r{i}.png"), right)
    status = main(
        ["calibrate", "--left", str(tmp_path / "l*.png"), "--right", str(tmp_path / "r*.png"),
         "--json", str(tmp_path / "out.json")]
    )  # fmt: skip
    assert status == EXIT_USAGE
    assert "usable in 2 of 2 views; at least 6 needed" in capsys.readouterr().err
    assert not (tmp_path / "out.json").exists()


def test_cli_unpaired_and_unreadable_images(tmp_path, capsys) -> None:
    img = np.zeros((720, 1280), np.uint8)
    for name in ("l0.png", "l1.png", "r0.png"):
        cv2.imwrite(str(tmp_path / name), img)
    base = ["calibrate", "--json", str(tmp_path / "o.json")]
    status = main([*base, "--left", str(tmp_path / "l*.png"), "--right", str(tmp_path / "r*")])
    assert status == EXIT_USAGE
    assert "--left matches 2 files, --right 1" in capsys.readouterr().err
    (tmp_path / "r1.png").write_bytes(b"not an image")
    status = main([*base, "--left", str(tmp_path / "l*.png"), "--right", str(tmp_path / "r*")])
    assert status == EXIT_USAGE
    assert "r1.png is unreadable" in capsys.readouterr().err
    status = main([*base, "--left", str(tmp_path / "x*.png"), "--right", str(tmp_path / "r*")])
    assert status == EXIT_USAGE
    assert "matches no file" in capsys.readouterr().err


def test_cli_bad_board_arguments(tmp_path, capsys) -> None:
    argv = ["calibrate", "--left", "a", "--right", "b", "--json", str(tmp_path / "o.json")]
    assert main([*argv, "--square", "0"]) == EXIT_USAGE
    assert "square_m=0.0: allowed [0.001, 1.0] m" in capsys.readouterr().err
    assert main([*argv, "--dictionary", "DICT_NOPE"]) == EXIT_USAGE
    assert "dictionary 'DICT_NOPE'" in capsys.readouterr().err
    assert main(["calibrate", "--left", "a", "--right", "b"]) == EXIT_USAGE
    assert "nothing would be saved" in capsys.readouterr().err


def test_save_load_roundtrip(tmp_path, rig) -> None:
    cal = truth_calibration(rig)
    cal.info["board"] = "charuco test"
    path = tmp_path / "c.yaml"
    vc.save(path, cal)
    assert path.read_text().startswith("%YAML")
    back = vc.load(path, image_size=(1280, 720))
    for name in ("K1", "D1", "K2", "D2", "R", "T", "R_task_cam", "t_task_cam"):
        np.testing.assert_array_equal(getattr(back, name), getattr(cal, name))
    assert back.image_size == (1280, 720)
    assert back.info["board"] == "charuco test"


def test_load_refuses_wrong_files(tmp_path, rig) -> None:
    good = tmp_path / "good.yaml"
    vc.save(good, truth_calibration(rig))
    with pytest.raises(
        CalibrationFileError, match="is for 1280x720 images; the cameras deliver 640x480"
    ):
        vc.load(good, image_size=(640, 480))
    wrong = tmp_path / "wrong.yaml"
    wrong.write_text(good.read_text().replace("paradapt-stereo-calibration", "ros-camera"))
    with pytest.raises(CalibrationFileError, match="schema 'ros-camera'; expected"):
        vc.load(wrong)
    version = tmp_path / "v.yaml"
    version.write_text(good.read_text().replace("schema_version: 1", "schema_version: 7"))
    with pytest.raises(CalibrationFileError, match="schema_version 7"):
        vc.load(version)
    text = good.read_text()
    start = text.index("K2:")
    missing = tmp_path / "m.yaml"
    missing.write_text(text[:start] + text[text.index("D2:") :])
    with pytest.raises(CalibrationFileError, match="matrix K2 missing"):
        vc.load(missing)
    with pytest.raises(CalibrationFileError, match="does not exist"):
        vc.load(tmp_path / "none.yaml")
    garbage = tmp_path / "g.yaml"
    garbage.write_text("{{{{ not yaml")
    with pytest.raises(CalibrationFileError):
        vc.load(garbage)


def test_tracker_refuses_unregistered_calibration(rig) -> None:
    from vision.tracker import StereoTracker

    cal = truth_calibration(rig)
    cal.R_task_cam = cal.t_task_cam = None
    with pytest.raises(CalibrationError, match="task-frame registration"):
        StereoTracker(cal)


def test_board_spec_validation() -> None:
    with pytest.raises(ValueError, match="board kind 'dots'"):
        BoardSpec("dots")
    with pytest.raises(ValueError, match=r"marker_m=0.08: allowed \(0, square_m=0.07\)"):
        BoardSpec(marker_m=0.08)
    with pytest.raises(ValueError, match="needs 200 markers; DICT_4X4_50 has only 50"):
        BoardSpec(cols=20, rows=20)
    with pytest.raises(ValueError, match=r"cols=1: allowed an integer in \[2, 64\]"):
        BoardSpec("chessboard", 1, 6)


def test_detectors_find_every_corner_precisely(rig) -> None:
    rng = np.random.default_rng(7)
    for spec in (CHARUCO, BoardSpec("chessboard", 9, 6, 0.07)):
        R, t = rig.random_board_pose(spec, rng)
        left, _ = rig.render_board(spec, R, t, rng)
        det = BoardDetector(spec).detect(left)
        assert det is not None and len(det) == spec.corner_count
        truth = rig.cameras[0].project(spec.corner_points() @ R.T + t)[det.ids]
        err = np.linalg.norm(det.image_points - truth, axis=1)
        assert np.sqrt(np.mean(err**2)) < 0.15, spec.kind
        assert BoardDetector(spec).detect(np.full((720, 1280), 90, np.uint8)) is None


def test_registration_from_known_points(rig) -> None:
    cal = truth_calibration(rig)
    t = rig.truth
    task = np.array([[0.3, 0.3], [1.8, 0.4], [1.0, 1.5], [0.5, 1.2]])
    p3 = np.column_stack([task, np.zeros(4)])
    cam = (p3 - t.t_task_cam) @ t.R_task_cam  # inverse of p_task = R p_cam + t
    cal.R_task_cam = cal.t_task_cam = None
    vc.register_from_points(cal, cam, task)
    np.testing.assert_allclose(cal.R_task_cam, t.R_task_cam, atol=1e-9)
    np.testing.assert_allclose(cal.t_task_cam, t.t_task_cam, atol=1e-9)
    with pytest.raises(ValueError, match="collinear"):
        vc.register_from_points(cal, cam[:3] * [1, 0, 0] + [0, 0, 1], task[:3])
    with pytest.raises(ValueError, match="need ≥ 3 pairs"):
        vc.register_from_points(cal, cam[:2], task[:2])


def test_cli_register_points(tmp_path, cli_charuco, rig) -> None:
    lines = ["left,right,x_m,y_m"]
    for i, p in enumerate([(0.4, 0.4), (1.7, 0.5), (1.1, 1.4), (0.6, 1.2)]):
        left, right = rig.render(p, frame=i)
        cv2.imwrite(str(tmp_path / f"ml{i}.png"), left)
        cv2.imwrite(str(tmp_path / f"mr{i}.png"), right)
        lines.append(f"ml{i}.png,mr{i}.png,{p[0]},{p[1]}")
    (tmp_path / "points.csv").write_text("\n".join(lines) + "\n")
    d = cli_charuco.directory
    out = tmp_path / "c.yaml"
    status = main(
        ["calibrate", "--left", str(d / "left_*.png"), "--right", str(d / "right_*.png"),
         "--out", str(out), "--register-points", str(tmp_path / "points.csv")]
    )  # fmt: skip
    assert status == EXIT_OK
    cal = vc.load(out)
    assert cal.registration_rms_m < 0.002
    assert np.linalg.norm(cal.R_task_cam - rig.truth.R_task_cam) < 5e-3


def test_plot_and_json_of_report(board_views, tmp_path: Path) -> None:
    rep = vc.calibrate_stereo(board_views["chessboard"][:7], BoardSpec("chessboard", 9, 6, 0.07),
                              half_split=False, joint_refine=False)  # fmt: skip
    doc = rep.to_json()
    assert doc["half_split"] == {}
    assert len(doc["per_view_rms_px"]) == 7
    vc.plot_residuals(tmp_path / "p.png", rep)
    assert (tmp_path / "p.png").stat().st_size > 1000
