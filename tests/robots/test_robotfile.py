"""Description files: the shipped examples load; bad input is refused naming key, line
and the allowed range; `describe` prints what was understood."""

from __future__ import annotations

import pytest

from paradapt.cli import main
from paradapt.robotfile import RobotFileError, dump_description, load_description, parse_description
from tests.robots.conftest import EXAMPLES, PLANAR4, SPATIAL8


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_descriptions_load_and_round_trip(path) -> None:  # noqa: ANN001
    desc = load_description(path)
    again = parse_description(dump_description(desc), "<dump>")
    assert again.cables == desc.cables and again.params == desc.params
    assert again.home == desc.home and again.kind == desc.kind


def test_examples_have_the_required_sizes() -> None:
    from paradapt.robotfile import load_robot

    p4, s8 = load_robot(PLANAR4), load_robot(SPATIAL8)
    assert (p4.n, p4.m) == (3, 4)
    assert (s8.n, s8.m) == (6, 8)


def _bad(replace: tuple[str, str], match: str, src=PLANAR4) -> None:  # noqa: ANN001
    text = src.read_text()
    assert replace[0] in text
    with pytest.raises(RobotFileError, match=match):
        parse_description(text.replace(*replace), "bad.yaml")


def test_refusals_name_key_line_and_range() -> None:
    _bad(("kind: xyth", "kind: xyzw"), r"bad.yaml, line 6: kind='xyzw' not allowed; allowed: xy, xyth, xyz")
    _bad(("mass_kg: 1.0", "mass_kg: -1.0"),
         r"line 9: platform.mass_kg=-1.0 out of range: allowed \[0.001, 10000\] kg")
    _bad(("tension_max_n: 100.0", "tension_max_n: 0"), r"line 14: cables\[0\].tension_max_n=0 out of range")
    _bad(("attachment: [-0.1, 0.05]", "attachment: [-0.1]"),
         r"line 14: cables\[0\].attachment=\[-0.1\] must be a list of 2 entries")
    _bad(("uncertain_anchors: all", "uncertain_anchors: some"), r"uncertain_anchors='some' not allowed")
    _bad(("home: [0.0, 0.0, 0.0]", "home: [0.0, 0.9, 0.0]"), r"home\[1\]=0.9 is outside workspace")
    _bad(("lo: [-0.6, -0.6, -0.3]", "lo: [-0.6, -0.6, -2.0]"), r"outside the allowed \[-pi/2, pi/2\]")
    _bad(("kind: xyth", "kind: xyth\ncolour: red"), r"unknown key\(s\) \['colour'\]")


def test_refuses_too_few_cables_and_unknown_parameters() -> None:
    text = PLANAR4.read_text()
    lines = [ln for ln in text.splitlines() if "name: c4" not in ln and "name: c3" not in ln]
    with pytest.raises(RobotFileError, match=r"2 actuators for a xyth platform \(n = 3\)"):
        parse_description("\n".join(lines), "bad.yaml")
    _bad(("anchor: [-1.0, 1.0]", "anchor: [cx, 1.0]"),
         r"cables\[0\].anchor\[0\] names 'cx', which is not under 'parameters'")


def test_refuses_a_layout_that_cannot_hold_every_direction() -> None:
    """Every cable through the platform centre: no moment about z (rank 2 < 3)."""
    text = PLANAR4.read_text().replace("attachment: [-0.1, 0.05]", "attachment: [0.0, 0.0]")
    for a in ("[0.1, 0.05]", "[0.1, -0.05]", "[-0.1, -0.05]"):
        text = text.replace(f"attachment: {a}", "attachment: [0.0, 0.0]")
    with pytest.raises(RobotFileError, match="rank 2 < n = 3"):
        parse_description(text, "bad.yaml")


def test_grouped_cables_must_share_limits() -> None:
    text = (EXAMPLES / "kamal_ol_molk.yaml").read_text()
    text = text.replace("{name: l3, anchor: [c, d], actuator: a1, tension_max_n: 80.0",
                        "{name: l3, anchor: [c, d], actuator: a1, tension_max_n: 70.0")
    with pytest.raises(RobotFileError, match="shares actuator 'a1'"):
        parse_description(text, "bad.yaml")


def test_describe_prints_dof_redundancy_and_feasibility(capsys) -> None:  # noqa: ANN001
    assert main(["describe", str(SPATIAL8)]) == 0
    out = capsys.readouterr().out
    assert "n = 6 task coordinates" in out and "redundancy m - n = 2" in out
    assert "24 parameters" in out and "feasible, tensions" in out


def test_describe_refuses_a_bad_file(tmp_path, capsys) -> None:  # noqa: ANN001
    bad = tmp_path / "r.yaml"
    bad.write_text(PLANAR4.read_text().replace("mass_kg: 1.0", "mass_kg: heavy"))
    assert main(["describe", str(bad)]) == 2
    assert "platform.mass_kg='heavy' out of range" in capsys.readouterr().err
