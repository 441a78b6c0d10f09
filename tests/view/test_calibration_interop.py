"""Calibrations of OpenCV's stereo sample, ROS camera_info pairs and Kalibr camchains,
converted here from a known calibration, triangulate as the native file does."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from paradapt.cli import EXIT_OK, EXIT_USAGE, main
from vision import calibration as vc
from vision.errors import CalibrationError, CalibrationFileError
from vision.interop import detect_format, load_calibration

SIZE = (1280, 720)


def known(n_coeffs: int = 5) -> vc.StereoCalibration:
    """A stereo pair like the lab's: 1.1 m baseline, toed in, distorted lenses (k3 = 0 as
    `paradapt calibrate` fixes it by default; 8 coefficients: the rational model)."""
    K1 = np.array([[1210.5, 0.0, 641.3], [0.0, 1208.9, 362.7], [0.0, 0.0, 1.0]])
    K2 = np.array([[1195.2, 0.0, 633.1], [0.0, 1197.4, 355.9], [0.0, 0.0, 1.0]])
    D1 = np.array([-0.112, 0.087, 4.1e-4, -2.3e-4, 0.0, 0.01, -0.02, 0.03])[:n_coeffs]
    D2 = np.array([-0.098, 0.071, -3.0e-4, 1.7e-4, 0.0, -0.01, 0.015, 0.02])[:n_coeffs]
    if n_coeffs == 4:
        D1, D2 = D1[:4], D2[:4]
    R = cv2.Rodrigues(np.array([0.012, -0.31, 0.004]))[0]
    T = np.array([-1.052, 0.013, 0.21])
    return vc.StereoCalibration(K1, D1, K2, D2, R, T, SIZE, rms_px=0.05)


def pixels(c: vc.StereoCalibration) -> tuple[np.ndarray, np.ndarray]:
    """A grid of points 1.5–3 m in front of the left camera, seen by both."""
    g = np.stack(np.meshgrid(np.linspace(-0.6, 0.6, 7), np.linspace(-0.4, 0.4, 5),
                             [1.5, 2.2, 3.0]), axis=-1).reshape(-1, 3)
    zero = np.zeros(3)
    left = cv2.projectPoints(g, zero, zero, c.K1, c.D1)[0].reshape(-1, 2)
    rvec = cv2.Rodrigues(c.R)[0]
    right = cv2.projectPoints(g, rvec, c.T.reshape(3, 1), c.K2, c.D2)[0].reshape(-1, 2)
    return left, right


def assert_same_triangulation(a: vc.StereoCalibration, b: vc.StereoCalibration) -> None:
    uv_l, uv_r = pixels(a)
    pa, _ = a.triangulate_px(uv_l, uv_r)
    pb, _ = b.triangulate_px(uv_l, uv_r)
    assert np.max(np.abs(pa - pb)) <= 1e-9
    assert b.image_size == a.image_size


def write_opencv_sample(c: vc.StereoCalibration, d: Path) -> tuple[Path, Path]:
    """intrinsics.yml and extrinsics.yml as OpenCV's samples/cpp/stereo_calib.cpp writes them."""
    intr, extr = d / "intrinsics.yml", d / "extrinsics.yml"
    fs = cv2.FileStorage(str(intr), cv2.FILE_STORAGE_WRITE)
    for key, m in (("M1", c.K1), ("D1", c.D1.reshape(1, -1)), ("M2", c.K2),
                   ("D2", c.D2.reshape(1, -1))):
        fs.write(key, m)
    fs.release()
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(c.K1, c.D1, c.K2, c.D2, c.image_size, c.R,
                                                c.T.reshape(3, 1))
    fs = cv2.FileStorage(str(extr), cv2.FILE_STORAGE_WRITE)
    for key, m in (("R", c.R), ("T", c.T.reshape(3, 1)), ("R1", R1), ("R2", R2), ("P1", P1),
                   ("P2", P2), ("Q", Q)):
        fs.write(key, m)
    fs.release()
    return intr, extr


def write_ros_pair(c: vc.StereoCalibration, d: Path, model: str) -> tuple[Path, Path]:
    """A camera_info pair as ROS's camera_calibration writes it (rectified stereo)."""
    R1, R2, P1, P2, _, _, _ = cv2.stereoRectify(c.K1, c.D1, c.K2, c.D2, c.image_size, c.R,
                                                c.T.reshape(3, 1), alpha=0)
    paths = []
    for name, K, D, Rr, P in (("left", c.K1, c.D1, R1, P1), ("right", c.K2, c.D2, R2, P2)):
        doc = {"image_width": c.image_size[0], "image_height": c.image_size[1],
               "camera_name": f"narrow_stereo/{name}",
               "camera_matrix": {"rows": 3, "cols": 3, "data": K.reshape(-1).tolist()},
               "distortion_model": model,
               "distortion_coefficients": {"rows": 1, "cols": int(D.size),
                                           "data": D.reshape(-1).tolist()},
               "rectification_matrix": {"rows": 3, "cols": 3, "data": Rr.reshape(-1).tolist()},
               "projection_matrix": {"rows": 3, "cols": 4, "data": P.reshape(-1).tolist()}}
        p = d / f"{name}.yaml"
        p.write_text(yaml.safe_dump(doc, sort_keys=False))
        paths.append(p)
    return paths[0], paths[1]


def write_kalibr(c: vc.StereoCalibration, path: Path) -> Path:
    """A Kalibr camchain (pinhole-radtan); T_cn_cnm1 maps cam0 points into cam1."""
    Tm = np.eye(4)
    Tm[:3, :3], Tm[:3, 3] = c.R, c.T
    cam = lambda K, D, extra: {  # noqa: E731
        "camera_model": "pinhole",
        "intrinsics": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])],
        "distortion_model": "radtan", "distortion_coeffs": D[:4].tolist(),
        "resolution": list(c.image_size), "rostopic": "/cam/image_raw", **extra}
    doc = {"cam0": cam(c.K1, c.D1, {"cam_overlaps": [1]}),
           "cam1": cam(c.K2, c.D2, {"cam_overlaps": [0], "T_cn_cnm1": Tm.tolist()})}
    path.write_text(yaml.safe_dump(doc))
    return path


def test_native_file_round_trips(tmp_path: Path) -> None:
    c = known()
    vc.save(tmp_path / "native.yaml", c)
    assert detect_format(tmp_path / "native.yaml") == "paradapt"
    assert_same_triangulation(c, load_calibration(tmp_path / "native.yaml", SIZE))


def test_opencv_stereo_sample_files(tmp_path: Path) -> None:
    c = known()
    intr, extr = write_opencv_sample(c, tmp_path)
    assert detect_format(intr) == "opencv-stereo"
    # the sample stores no image size: the cameras' is given
    assert_same_triangulation(c, load_calibration(f"{intr},{extr}", SIZE))
    assert_same_triangulation(c, load_calibration(intr, SIZE))  # extrinsics.yml beside it
    with pytest.raises(CalibrationFileError, match="no image size"):
        load_calibration(intr)


def test_opencv_single_file_with_image_size(tmp_path: Path) -> None:
    c = known()
    p = tmp_path / "stereo.yml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    fs.write("imageSize", np.array([[SIZE[0], SIZE[1]]], dtype=np.int32))
    for key, m in (("M1", c.K1), ("D1", c.D1), ("M2", c.K2), ("D2", c.D2), ("R", c.R),
                   ("T", c.T)):
        fs.write(key, m)
    fs.release()
    assert_same_triangulation(c, load_calibration(p))
    with pytest.raises(CalibrationFileError, match="1280x720 images; the cameras deliver 640x480"):
        load_calibration(p, (640, 480))


@pytest.mark.parametrize("n_coeffs, model", [(5, "plumb_bob"), (8, "rational_polynomial")])
def test_ros_camera_info_pair(tmp_path: Path, n_coeffs: int, model: str) -> None:
    c = known(n_coeffs)
    left, right = write_ros_pair(c, tmp_path, model)
    assert detect_format(left) == "ros-camera-info"
    assert_same_triangulation(c, load_calibration(f"{left},{right}", SIZE))
    assert_same_triangulation(c, load_calibration(tmp_path, SIZE))  # the directory
    with pytest.raises(CalibrationFileError, match="needs the pair"):
        load_calibration(left)


def test_kalibr_camchain(tmp_path: Path) -> None:
    c = known(4)
    p = write_kalibr(c, tmp_path / "camchain.yaml")
    assert detect_format(p) == "kalibr"
    assert_same_triangulation(c, load_calibration(p, SIZE))


@pytest.mark.parametrize("n_coeffs, model", [(4, "plumb_bob"), (5, "plumb_bob"),
                                             (8, "rational_polynomial")])
def test_ros_export_names_the_model_of_its_coefficients(tmp_path: Path, n_coeffs: int,
                                                        model: str) -> None:
    c = known(n_coeffs)
    paths = vc.save_ros_camera_info(tmp_path, c)
    for p in paths:
        doc = yaml.safe_load(p.read_text())
        assert doc["distortion_model"] == model
        assert len(doc["distortion_coefficients"]["data"]) == (5 if n_coeffs == 4 else n_coeffs)
    assert_same_triangulation(c, load_calibration(tmp_path, SIZE))


def test_ros_export_refuses_coefficients_ros_cannot_name(tmp_path: Path) -> None:
    c = known()
    c.D1 = np.r_[c.D1, np.zeros(9)]  # OpenCV's 14-coefficient tilted model
    with pytest.raises(CalibrationFileError, match="14 distortion coefficients.*no ROS"):
        vc.save_ros_camera_info(tmp_path, c)


def test_fisheye_and_unknown_files_are_refused(tmp_path: Path) -> None:
    c = known(4)
    left, right = write_ros_pair(c, tmp_path, "equidistant")
    with pytest.raises(CalibrationFileError, match="distortion_model 'equidistant'"):
        load_calibration(f"{left},{right}")
    k = write_kalibr(c, tmp_path / "camchain.yaml")
    doc = yaml.safe_load(k.read_text())
    doc["cam0"]["distortion_model"] = "equidistant"
    k.write_text(yaml.safe_dump(doc))
    with pytest.raises(CalibrationFileError, match="cam0.distortion_model 'equidistant'"):
        load_calibration(k)
    other = tmp_path / "other.yaml"
    other.write_text("foo: 1\n")
    with pytest.raises(CalibrationFileError, match="not a format this build reads"):
        load_calibration(other)
    with pytest.raises(CalibrationFileError, match="does not exist"):
        load_calibration(tmp_path / "absent.yaml")


def test_calibrate_imports_a_foreign_file_into_the_native_format(tmp_path: Path,
                                                                 capsys) -> None:  # noqa: ANN001
    c = known(4)
    k = write_kalibr(c, tmp_path / "camchain.yaml")
    out = tmp_path / "stereo.yaml"
    assert main(["calibrate", "--from", str(k), "--out", str(out),
                 "--ros-dir", str(tmp_path / "ros")]) == EXIT_OK
    assert "imported kalibr calibration" in capsys.readouterr().out
    assert_same_triangulation(c, vc.load(out, SIZE))
    assert_same_triangulation(c, load_calibration(tmp_path / "ros", SIZE))
    assert main(["calibrate", "--from", str(tmp_path / "absent.yaml"), "--out", str(out)]) == \
        EXIT_USAGE
    assert "does not exist" in capsys.readouterr().err
    intr, _ = write_opencv_sample(c, tmp_path)
    assert main(["calibrate", "--from", str(intr), "--image-size", "1280x720", "--out",
                 str(tmp_path / "s2.yaml")]) == EXIT_OK
    assert main(["calibrate", "--from", str(intr), "--image-size", "big", "--out",
                 str(tmp_path / "s3.yaml")]) == EXIT_USAGE


def test_the_tracker_config_reads_a_foreign_calibration(tmp_path: Path) -> None:
    from hal.tracker_vision import camera_tracker_from_config

    c = known(4)
    k = write_kalibr(c, tmp_path / "camchain.yaml")

    class NoCamera:  # the tracker is built, never opened
        def __init__(self, *a: object) -> None:
            raise AssertionError("no camera may open while building the tracker")

    # read and size-checked; a foreign file holds no task-frame registration, which the
    # tracker needs (import it with `paradapt calibrate --from FILE --register-board ...`)
    with pytest.raises(CalibrationError, match="task-frame registration"):
        camera_tracker_from_config({"calibration": str(k), "width": 1280, "height": 720},
                                   capture_factory=NoCamera)
    with pytest.raises(CalibrationFileError, match="1280x720 images; the cameras deliver 640x480"):
        camera_tracker_from_config({"calibration": str(k), "width": 640, "height": 480},
                                   capture_factory=NoCamera)
