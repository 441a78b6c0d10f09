"""The plant engine key (``plant.engine``) and its refusals; these run without MuJoCo
installed too (the MuJoCo plant itself: test_mujoco_plant.py)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from control.robots import get_robot
from paradapt.scenario import ScenarioError, load_scenario
from sim_backend.engines import make_plant


def test_unknown_engine_is_refused_naming_the_allowed_ones(tmp_path: Path) -> None:
    from paradapt.cli import main

    with pytest.raises(ScenarioError, match="plant.engine='bullet' not allowed; allowed: "
                                            "paradapt, mujoco"):
        load_scenario(overrides=["plant.engine=bullet"])
    assert main(["run", "--set", "plant.engine=bullet", "--out", str(tmp_path / "r"),
                 "--quiet", "--no-plots"]) == 2
    with pytest.raises(ValueError, match="allowed: paradapt, mujoco"):
        robot = get_robot("kamal")
        make_plant(robot, robot.true_parameters(), [1.0, 0.9], engine="bullet")


def test_missing_mujoco_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    robot = get_robot("kamal")
    with pytest.raises(ImportError, match=r"pip install 'paradapt\[mujoco\]'"):
        make_plant(robot, robot.true_parameters(), [1.0, 0.9], engine="mujoco")


def test_default_engine_is_the_own_plant_and_a_file_without_the_section_loads() -> None:
    from sim_backend.plant import Plant

    scn = load_scenario()
    assert scn.plant["engine"] == "paradapt"
    robot = get_robot("kamal")
    assert type(make_plant(robot, robot.true_parameters(), [1.0, 0.9])) is Plant
