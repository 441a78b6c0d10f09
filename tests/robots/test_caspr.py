"""CASPR import: the test models (written for this project in CASPR's SCDM layout, in
tests/robots/data/) convert to descriptions whose geometry matches the XML; what cannot
be represented is refused naming element and line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from control.robots.described import DescribedCableRobot, expm_so3
from paradapt.caspr import CasprError, _rot_xyz, import_caspr
from paradapt.cli import main
from paradapt.robotfile import load_description

DATA = Path(__file__).parent / "data"


def test_spatial_import_round_trips_through_the_command(tmp_path) -> None:  # noqa: ANN001
    out = tmp_path / "box8.yaml"
    assert main(["import-caspr", str(DATA / "box8_bodies.xml"), str(DATA / "box8_cables.xml"),
                 "--out", str(out)]) == 0
    desc = load_description(out)
    assert desc.kind == "xyz" and len(desc.cables) == 8 and len(desc.params) == 24
    assert desc.home == (0.05, -0.05, 1.5, 0.0, 0.0, 0.0)
    # R0 of the Euler XYZ q_initial
    np.testing.assert_allclose(expm_so3(np.asarray(desc.home_rotation)),
                               _rot_xyz(0.1, -0.05, 0.15), atol=1e-12)
    robot = DescribedCableRobot(desc)
    anchors = robot.anchors(robot.nominal_parameters().kin)
    np.testing.assert_allclose(anchors[0], [-1.2, -1.1, 0.3])
    assert desc.actuators[0].tension_min_n == 5 and desc.actuators[0].tension_max_n == 150
    assert desc.gravity_m_s2 == (0.0, 0.0, -9.81)


def test_planar_import_with_com_reference() -> None:
    desc = import_caspr(DATA / "plate4_bodies.xml", DATA / "plate4_cables.xml")
    assert desc.kind == "xyth" and desc.home == (0.1, 0.0, 0.05)
    assert desc.cables[0].attachment == (-0.15, 0.08)
    assert desc.workspace_lo == (-0.8, -0.8, -0.5)


@pytest.mark.parametrize("bodies,cables,cset,match", [
    ("twolink_bodies.xml", "plate4_cables.xml", None,
     r"twolink_bodies.xml, line 25: <link_rigid>: 2 links: only single-link"),
    ("box8_bodies.xml", "box8_cables.xml", "with_pulley",
     r"box8_cables.xml, line \d+: <base_rotating_pulley>: .* not supported"),
    ("box8_bodies.xml", "box8_cables.xml", "nope",
     r"cable set 'nope' not found; sets: \['crossed', 'with_pulley'\]"),
])
def test_refusals_name_element_and_line(bodies: str, cables: str, cset: str | None,
                                        match: str) -> None:
    with pytest.raises(CasprError, match=match):
        import_caspr(DATA / bodies, DATA / cables, cset)


def test_unknown_joint_and_cable_model_refused(tmp_path) -> None:  # noqa: ANN001
    b = tmp_path / "b.xml"
    b.write_text((DATA / "plate4_bodies.xml").read_text().replace("PLANAR_XY", "SPHERICAL"))
    with pytest.raises(CasprError, match=r"line 6: <joint>: joint type 'SPHERICAL' not supported"):
        import_caspr(b, DATA / "plate4_cables.xml")
    c = tmp_path / "c.xml"
    c.write_text((DATA / "plate4_cables.xml").read_text().replace("cable_ideal", "cable_spring"))
    with pytest.raises(CasprError, match=r"cable model <cable_spring> not supported"):
        import_caspr(DATA / "plate4_bodies.xml", c)
