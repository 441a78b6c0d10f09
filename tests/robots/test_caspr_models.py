"""CASPR's own models (github darwinlau/CASPR, data/model_config/models/SCDM/; their
numbers transcribed into tests/robots/data/ in CASPR's file layout): they import (or are
refused, naming what cannot be represented), their derived default scenario passes the
run's own pre-start check (or, where the robot cannot hold home under the uncertainty,
the run refuses naming time and pose), the planar one tracks within the accuracy limits,
and CAROCA, IPAnema 2 and CoGiRo are run and compared as the shipped examples are
. docs/figures/cable-robots.md gives the full-length figures of each,
including what they do not meet."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from control.robots.described import DescribedCableRobot
from paradapt.caspr import CasprError, import_caspr
from paradapt.experiment import build, run_built
from paradapt.robotfile import dump_description
from paradapt.scenario import ScenarioError, load_scenario

DATA = Path(__file__).parent / "data"


def _imported(tmp: Path, model: str, cable_set: str | None = None) -> Path:
    desc = import_caspr(DATA / f"{model}_bodies.xml", DATA / f"{model}_cables.xml", cable_set)
    out = tmp / f"{model}_{cable_set or 'default'}.yaml"
    out.write_text(dump_description(desc))
    return out


def test_caspr_models_import_with_their_geometry(tmp_path: Path) -> None:
    kntu = DescribedCableRobot(import_caspr(DATA / "kntu_planar_bodies.xml",
                                            DATA / "kntu_planar_cables.xml"))
    assert (kntu.kind, kntu.m, kntu.desc.mass_kg) == ("xyth", 4, 5.0)
    np.testing.assert_allclose(kntu.anchors(kntu.nominal_parameters().kin)[2], [1.12, -1.05])
    assert kntu.desc.cables[3].attachment == (0.15, 0.0)
    caroca = DescribedCableRobot(import_caspr(DATA / "caroca_bodies.xml",
                                              DATA / "caroca_cables.xml"))
    assert (caroca.kind, caroca.m, caroca.desc.mass_kg) == ("xyz", 8, 150.0)
    anchors = caroca.anchors(caroca.nominal_parameters().kin)
    np.testing.assert_allclose(anchors[6], [1.359, 3.159, 3.221])
    assert np.all(anchors[:, 2] == 3.221)  # suspended: every anchor above the platform
    gz = import_caspr(DATA / "caroca_bodies.xml", DATA / "caroca_cables.xml", "gazebo_sim")
    assert gz.cables[0].attachment == (0.6, -0.3, -0.2)
    ipa = import_caspr(DATA / "ipanema1_bodies.xml", DATA / "ipanema1_cables.xml",
                       "IROS_CASPR_2016")
    assert ipa.actuators[0].tension_max_n == 720.0 and ipa.home == (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


def test_caroca_rotating_pulleys_refused_with_element_and_line() -> None:
    with pytest.raises(CasprError, match=r"caroca_cables.xml, line \d+: <base_rotating_pulley>"):
        import_caspr(DATA / "caroca_bodies.xml", DATA / "caroca_cables.xml",
                     "with_rotating_pulleys")


@pytest.mark.parametrize("model,cable_set", [("kntu_planar", None), ("caroca", None),
                                             ("caroca", "gazebo_sim"),
                                             ("ipanema1", "IROS_CASPR_2016"),
                                             ("cubic_spatial", None),
                                             ("swinburne", "full_constrainted"),
                                             ("crs", None)])
def test_derived_scenario_passes_the_runs_own_check(tmp_path: Path, model: str,
                                                   cable_set: str | None) -> None:
    """The default trajectory is sized so that the pre-start check (initial estimates and
    the uncertainty box's corners) accepts it: build() would raise otherwise. IPAnema's
    IROS set needed a smaller figure-eight than the nominal model alone allows; the Cable
    Robot Simulator's 14 kN cables are inside the scenario's effort range (1e5 N, the
    description's own limit; it was 1e4)."""
    path = _imported(tmp_path, model, cable_set)
    b = build(load_scenario(robot=str(path), overrides=["duration_s=6"]))
    assert b.law.name == "theorem1"


def test_home_infeasible_under_uncertainty_is_refused_before_the_run(tmp_path: Path) -> None:
    """IPAnema 1's 'original' set attaches every cable to four points 6 cm from the
    centre: with the anchors 5 % of the frame (0.4 m) off, some corner of the uncertainty
    box cannot hold home at all, so no trajectory size helps and the run refuses."""
    path = _imported(tmp_path, "ipanema1")
    with pytest.raises(ScenarioError, match=r"at t=0\.000 s .* under the uncertainty-box corner"):
        build(load_scenario(robot=str(path), overrides=["duration_s=2"]))


@pytest.mark.slow
def test_kntu_planar_tracks_within_the_limits(tmp_path: Path) -> None:
    """KNTU_planar, default scenario, 12 s: steady RMS ≤ 1 mm and ≤ 0.2°, no fault,
    tensions in [0.001, 60] N. (The non-adaptive law is within 2× of it on this
    horizontal robot with low tensions: docs/figures/cable-robots.md says why; no 10× claim here.)"""
    path = _imported(tmp_path, "kntu_planar")
    res = run_built(build(load_scenario(robot=str(path), overrides=["duration_s=12"])),
                    tmp_path / "run")
    assert res["faults"] == []
    steady = np.asarray(res["steady_rms_error"])
    assert np.all(steady <= [1e-3, 1e-3, math.radians(0.2)]), steady
    assert min(res["tension_min_n"]) >= 0.001 - 1e-9 and max(res["tension_max_n"]) <= 60 + 1e-9


def test_derived_scenario_keeps_each_cables_rating(tmp_path: Path) -> None:
    """IPAnema 1's IROS set limits cable 6 to 200 N and the others to 720 N: the law's
    distribution and saturation keep each cable's own limit (one weak cable does not cap
    the seven others at 200 N)."""
    b = build(load_scenario(robot=str(_imported(tmp_path, "ipanema1", "IROS_CASPR_2016")),
                            overrides=["duration_s=2"]))
    hi = np.asarray(b.law.effort.limit_hi)
    assert hi[5] == 200.0 and np.all(np.delete(hi, 5) == 720.0)
    np.testing.assert_array_equal(b.law._hi, hi)  # noqa: SLF001 - the distribution's bounds


def test_parent_location_offsets_the_home_pose_and_the_workspace() -> None:
    """Cubic_Spatial puts its joint at (0.12, 0.06, 0.03) in the base frame: q_initial
    (0.38, 0.44, 0.47) is the centre of the unit cube, and q_min/q_max (0 … 0.76, 0.88,
    0.94) keep the platform 0.12, 0.06, 0.03 m from the faces."""
    d = import_caspr(DATA / "cubic_spatial_bodies.xml", DATA / "cubic_spatial_cables.xml")
    np.testing.assert_allclose(d.home[:3], [0.5, 0.5, 0.5])
    np.testing.assert_allclose(d.workspace_lo[:3], [0.12, 0.06, 0.03])
    np.testing.assert_allclose(d.workspace_hi[:3], [0.88, 0.94, 0.97])


def test_conditioning_guard_follows_the_robots_own_geometry(tmp_path: Path) -> None:
    """cond(Ĵᵀ) mixes metres and radians: Cubic_Spatial's 12 × 6 × 3 cm platform in a 1 m
    cube has 65 at home under its true geometry, so the derived guard is above the
    hand-written robots' 50 (which stopped its run at t = 0); the shipped examples keep 50."""
    from paradapt.robotfile import default_scenario
    from tests.robots.conftest import PLANAR4, SPATIAL8

    cubic = default_scenario(_imported(tmp_path, "cubic_spatial"))["safety"]["max_condition"]
    assert cubic > 1.5 * 65.0
    for shipped in (PLANAR4, SPATIAL8):
        assert default_scenario(shipped)["safety"]["max_condition"] == 50.0


def test_older_layout_read_and_six_cables_refused() -> None:
    """NIST RoboCrane is in CASPR's older layout (<links> at the top) and has 6 cables for
    6 DOF: read, then refused by the description's check (a cable robot needs m ≥ n + 1;
    Theorem 1's tension distribution needs the redundancy)."""
    from paradapt.robotfile import RobotFileError, parse_description

    desc = import_caspr(DATA / "nist_robocrane_bodies.xml", DATA / "nist_robocrane_cables.xml")
    assert desc.home[:3] == (0.0, 0.0, 1.5) and len(desc.cables) == 6
    with pytest.raises(RobotFileError, match=r"6 actuators for a xyz platform \(n = 6\); a cable "
                       r"robot needs m >= n \+ 1 = 7"):
        parse_description(dump_description(desc), "nist.yaml")


@pytest.mark.parametrize("model,cable_set", [("swinburne", None),
                                             ("ipanema2", "IROS_CASPR_2016")])
def test_home_not_holdable_under_the_uncertainty_box_is_refused(tmp_path: Path, model: str,
                                                               cable_set: str | None) -> None:
    """Swinburne's suspended set and IPAnema 2's IROS set cannot hold home at some corner
    of the ±8 %-of-frame anchor box (0.4–0.5 m here): refused before the run, at t = 0."""
    path = _imported(tmp_path, model, cable_set)
    with pytest.raises(ScenarioError, match=r"at t=0\.000 s .* under the uncertainty-box corner"):
        build(load_scenario(robot=str(path), overrides=["duration_s=2"]))


def _check_pair_caspr(path: Path, tmp: Path) -> None:
    from tests.robots.test_described_runs import _check_pair

    _check_pair(str(path), tmp)


@pytest.mark.slow
@pytest.mark.parametrize("model,cable_set", [("caroca", None), ("ipanema2", None),
                                             ("cogiro", None)])
def test_caspr_model_runs_and_compares_like_the_examples(tmp_path: Path, model: str,
                                                         cable_set: str | None) -> None:
    """The default scenario on the robot as built, the estimates starting 5 % of the
    frame off on the anchors and 10 % off on the dynamics, 0.1 mm camera noise, 12 s:
    steady RMS ≤ 1 mm and ≤ 0.2° per axis, tensions in limits, no fault, no saturation,
    and the non-adaptive law from the same start ≥ 10× worse on some axis (CAROCA
    150 kg, IPAnema 2 10 kg, CoGiRo 91 kg)."""
    _check_pair_caspr(_imported(tmp_path, model, cable_set), tmp_path)
