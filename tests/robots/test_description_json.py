"""A described robot crosses a process boundary as data: the serial backend's simulated
firmware builds the plant from the description's JSON, never by reading the user's file
(the simulator imports nothing of the application)."""

from __future__ import annotations

from pathlib import Path

import pytest

from control.robots.described import DescribedCableRobot, description_from_json, description_to_json
from paradapt.robotfile import load_robot

ROBOTS = sorted((Path(__file__).resolve().parents[2] / "paradapt" / "robots").glob("*.yaml"))


@pytest.mark.parametrize("path", ROBOTS, ids=[p.stem for p in ROBOTS])
def test_a_description_round_trips_through_json(path: Path) -> None:
    robot = load_robot(path)
    back = description_from_json(description_to_json(robot.desc))
    assert back == robot.desc
    again = DescribedCableRobot(back)
    assert again.m == robot.m and again.n == robot.n
    p = robot.true_parameters()
    assert list(again.actuator_positions(again.desc.home, p)) == list(
        robot.actuator_positions(robot.desc.home, p))


def test_a_text_that_is_not_a_description_is_refused() -> None:
    with pytest.raises(ValueError, match="not a robot description's JSON"):
        description_from_json('{"name": "x"}')
