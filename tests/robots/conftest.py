"""Shared fixtures: the shipped example descriptions and an asymmetric spatial body."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest

from paradapt.robotfile import load_robot, parse_description

EXAMPLES = Path(str(resources.files("paradapt") / "robots"))
PLANAR4 = EXAMPLES / "planar4.yaml"
SPATIAL8 = EXAMPLES / "spatial8.yaml"


def asymmetric(kind: str = "xyz"):  # noqa: ANN201
    """The spatial example with a centre of mass off p, an anisotropic inertia with
    products, and a tilted home orientation (the shipped one is too symmetric to catch a
    wrong Coriolis term); or the planar example with the com off centre."""
    text = (SPATIAL8 if kind == "xyz" else PLANAR4).read_text()
    if kind == "xyz":
        text = text.replace("com_m: [0.0, 0.0, 0.0]", "com_m: [0.03, -0.02, 0.05]")
        text = text.replace("inertia_kgm2: [0.03, 0.03, 0.03, 0.0, 0.0, 0.0]",
                            "inertia_kgm2: [0.05, 0.03, 0.02, 0.004, -0.003, 0.002]")
        text = text.replace("home_orientation_rad: [0.0, 0.0, 0.0]",
                            "home_orientation_rad: [0.2, -0.1, 0.3]")
    else:
        text = text.replace("com_m: [0.0, 0.0]", "com_m: [0.03, -0.02]")
    return load_robot_text(text)


def load_robot_text(text: str):  # noqa: ANN201
    from control.robots.described import DescribedCableRobot

    return DescribedCableRobot(parse_description(text, "<test>"))


@pytest.fixture(params=["planar4", "spatial8"])
def example(request):  # noqa: ANN001, ANN201
    return load_robot(EXAMPLES / f"{request.param}.yaml")
