"""Shared, session-cached rendered data for the vision tests.

Rendering a board view costs ~0.15 s; every calibration test reuses the same views
and the same ``paradapt calibrate`` runs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from paradapt.cli import main
from sim_backend.camera import SimStereoRig
from vision.boards import BoardSpec
from vision.calibration import StereoCalibration, plane_board_pose

CHARUCO = BoardSpec()
CHESSBOARD = BoardSpec("chessboard", 9, 6, 0.07)
#: registration board origin in the task frame (top-left pattern corner), m
REG_ORIGIN = (0.7, 1.3)
VIEWS = 10


@dataclass
class CliCalibration:
    """Files written by one ``paradapt calibrate`` run on rendered views."""

    directory: Path
    yaml: Path
    json: Path
    plot: Path
    ros_dir: Path
    report: dict
    exit_status: int


@pytest.fixture(scope="session")
def rig() -> SimStereoRig:
    return SimStereoRig()


def truth_calibration(rig: SimStereoRig) -> StereoCalibration:
    """A StereoCalibration holding the rig's true parameters."""
    return rig.truth.calibration()


@pytest.fixture(scope="session")
def board_views(rig: SimStereoRig) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    return {
        "charuco": rig.render_board_views(CHARUCO, VIEWS, seed=1),
        "chessboard": rig.render_board_views(CHESSBOARD, VIEWS, seed=2),
    }


def _write_views(directory: Path, views: list[tuple[np.ndarray, np.ndarray]]) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for i, (left, right) in enumerate(views):
        cv2.imwrite(str(directory / f"left_{i:02d}.png"), left)
        cv2.imwrite(str(directory / f"right_{i:02d}.png"), right)


def _run_cli(rig: SimStereoRig, spec: BoardSpec, views, directory: Path) -> CliCalibration:
    _write_views(directory, views)
    R, t = plane_board_pose(REG_ORIGIN)
    reg_l, reg_r = rig.render_board(spec, R, t)
    cv2.imwrite(str(directory / "reg_left.png"), reg_l)
    cv2.imwrite(str(directory / "reg_right.png"), reg_r)
    out = CliCalibration(
        directory,
        directory / "calib.yaml",
        directory / "calib.json",
        directory / "residuals.png",
        directory / "ros",
        {},
        -1,
    )
    argv = [
        "calibrate",
        "--left", str(directory / "left_*.png"),
        "--right", str(directory / "right_*.png"),
        "--board", spec.kind,
        "--cols", str(spec.cols),
        "--rows", str(spec.rows),
        "--square", str(spec.square_m),
        "--out", str(out.yaml),
        "--json", str(out.json),
        "--plot", str(out.plot),
        "--ros-dir", str(out.ros_dir),
        "--register-board", str(directory / "reg_left.png"), str(directory / "reg_right.png"),
        "--register-origin", f"{REG_ORIGIN[0]},{REG_ORIGIN[1]}",
    ]  # fmt: skip
    if spec.kind == "charuco":
        argv += ["--marker", str(spec.marker_m), "--dictionary", spec.dictionary]
    out.exit_status = main(argv)
    out.report = json.loads(out.json.read_text())
    return out


@pytest.fixture(scope="session")
def cli_charuco(rig, board_views, tmp_path_factory) -> CliCalibration:
    return _run_cli(rig, CHARUCO, board_views["charuco"], tmp_path_factory.mktemp("charuco"))


@pytest.fixture(scope="session")
def cli_chessboard(rig, board_views, tmp_path_factory) -> CliCalibration:
    return _run_cli(
        rig, CHESSBOARD, board_views["chessboard"], tmp_path_factory.mktemp("chessboard")
    )
