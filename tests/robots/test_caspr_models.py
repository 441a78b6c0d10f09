"""CASPR's own models (KNTU_planar, CAROCA, IPAnema 1 from github darwinlau/CASPR, their
numbers transcribed into tests/robots/data/ in this project's file layout): they import,
their derived default scenario passes the run's own pre-start check (or, where the
robot cannot hold home under the uncertainty, the run refuses naming time and pose), and
the planar one tracks within the accuracy limits. README "Other cable robots" gives the
full-length figures of each, including what they do not meet."""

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
                                             ("ipanema1", "IROS_CASPR_2016")])
def test_derived_scenario_passes_the_runs_own_check(tmp_path: Path, model: str,
                                                   cable_set: str | None) -> None:
    """The default trajectory is sized so that the pre-start check (initial estimates and
    the uncertainty box's corners) accepts it: build() would raise otherwise. IPAnema's
    IROS set needed a smaller figure-eight than the nominal model alone allows."""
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
    horizontal robot with low tensions: README says why; no 10× claim here.)"""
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
