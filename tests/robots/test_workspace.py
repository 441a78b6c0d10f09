"""Wrench-feasible workspace: the pure check (control/workspace.py) against the LP oracle,
and `paradapt workspace` writing its map and data."""

from __future__ import annotations

import csv

import numpy as np

from control.distribution import feasible_lp
from control.workspace import box_corners, pose_feasible, required_wrenches
from paradapt.cli import main
from paradapt.robotfile import load_robot
from tests.robots.conftest import PLANAR4, SPATIAL8


def test_pose_feasibility_agrees_with_the_lp_oracle() -> None:
    robot = load_robot(PLANAR4)
    p = robot.true_parameters()
    rng = np.random.default_rng(1)
    agree = 0
    outcomes = set()
    for _ in range(120):
        x = np.r_[rng.uniform(-0.9, 0.9, 2), rng.uniform(-0.3, 0.3)]
        ok = pose_feasible(robot, x, p, robot.effort_min, robot.effort_max)
        a = robot.wrench_matrix(x, p)
        w = required_wrenches(robot, x, p.dyn, np.zeros(3), 0.0)[0]
        assert ok == feasible_lp(a, w, robot.effort_min, robot.effort_max)
        agree += 1
        outcomes.add(ok)
    assert outcomes == {True, False}  # the sample crosses the workspace boundary


def test_margins_shrink_the_workspace() -> None:
    robot = load_robot(PLANAR4)
    p = robot.true_parameters()
    x = np.array([0.0, 0.55, 0.0])
    assert pose_feasible(robot, x, p, robot.effort_min, robot.effort_max)
    assert not pose_feasible(robot, x, p, robot.effort_min, robot.effort_max,
                             w_ext=np.array([0.0, -120.0, 0.0]))
    assert not pose_feasible(robot, x, p, robot.effort_min, robot.effort_max, acc_margin=150.0)


def test_box_corners() -> None:
    c = box_corners(np.zeros(3), np.ones(3))
    assert len(c) == 8 and {tuple(v) for v in c} == {(a, b, d) for a in (0, 1) for b in (0, 1)
                                                      for d in (0, 1)}
    many = box_corners(np.zeros(40), np.ones(40), limit=32, seed=3)
    assert len(many) == 32 and all(set(np.unique(v)) <= {0.0, 1.0} for v in many)


def test_workspace_command_writes_map_and_data(tmp_path) -> None:  # noqa: ANN001
    out = tmp_path / "ws"
    assert main(["workspace", str(PLANAR4), "--step", "0.1", "--out", str(out)]) == 0
    assert (out / "workspace.png").stat().st_size > 1000
    rows = list(csv.DictReader((out / "workspace.csv").open()))
    flags = {r["feasible"] for r in rows}
    assert flags == {"0", "1"}
    robot = load_robot(PLANAR4)
    for r in rows[::17]:
        x = np.array([float(r["x_m"]), float(r["y_m"]), 0.0])
        ok = pose_feasible(robot, x, robot.true_parameters(), robot.effort_min, robot.effort_max)
        assert ok == (r["feasible"] == "1")


def test_workspace_command_spatial_slices_and_refusals(tmp_path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "ws8"
    assert main(["workspace", str(SPATIAL8), "--step", "0.25", "--slices", "2", "--out",
                 str(out)]) == 0
    rows = list(csv.DictReader((out / "workspace.csv").open()))
    assert len({r["z_m"] for r in rows}) == 2
    assert main(["workspace", str(SPATIAL8), "--wrench", "1,2", "--out", str(out)]) == 2
    assert "--wrench has 2 entries; spatial8 needs 6" in capsys.readouterr().err
