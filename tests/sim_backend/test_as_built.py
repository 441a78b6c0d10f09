"""The robot as built: the simulated plant deviates from the description the controller is
given, and the encoders' home lengths are measured (docs/simulation/robot-as-built.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from paradapt.cli import main
from paradapt.experiment import build, open_backend
from paradapt.scenario import ScenarioError, load_scenario

ROBOTS = Path(__file__).resolve().parents[2] / "paradapt" / "robots"


def _run(tmp_path: Path, *sets: str, name: str = "r") -> dict:
    out = tmp_path / name
    args = ["run", "--quiet", "--no-plots", "--no-mcap", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    return json.loads((out / "summary.json").read_text())


def test_the_default_plant_is_built_off_its_description_and_the_estimates_start_at_nominal(
) -> None:
    b = build(load_scenario())
    nom = b.robot.nominal_parameters()
    np.testing.assert_array_equal(b.law.theta_k0, nom.kin)
    np.testing.assert_array_equal(b.law.theta_m0, nom.dyn)
    rel_k = b.true.kin / nom.kin - 1
    rel_m = b.true.dyn / nom.dyn - 1
    assert np.all(np.abs(rel_k) <= 0.02) and np.all(np.abs(rel_m) <= 0.10)
    assert np.all(rel_k != 0) and np.all(rel_m != 0)
    # the plant's model is the frame as built; the controller's keeps the drawing
    np.testing.assert_array_equal(b.plant_params.kin, b.true.kin)
    assert b.robot.true_parameters().kin.tolist() == nom.kin.tolist()
    # another seed, another robot
    b1 = build(load_scenario(overrides=["seed=1"]))
    assert not np.allclose(b1.true.kin, b.true.kin)


def test_encoders_are_homed_to_the_measured_lengths_not_the_plants() -> None:
    b = build(load_scenario())
    ab = b.as_built
    err = np.asarray(ab.home_errors_m)
    assert err.shape == (3,) and np.all(err != 0) and np.all(np.abs(err) < 5e-3)
    rig = open_backend(b)
    world = rig.info["world"]
    np.testing.assert_allclose(world.q_home, ab.home_true_m, atol=1e-12)
    _, sample = rig.encoders._read(0.0)
    np.testing.assert_allclose(sample.q, ab.home_measured_m, atol=2e-6)  # one count


def test_todays_behaviour_is_one_option_away() -> None:
    b = build(load_scenario(overrides=["as_built.mode=none", "sensors.home_lengths=exact"]))
    nom = b.robot.nominal_parameters()
    np.testing.assert_array_equal(b.true.kin, nom.kin)
    np.testing.assert_array_equal(b.true.dyn, nom.dyn)
    assert b.as_built.home_errors_m == [0.0, 0.0, 0.0]


def test_exact_deviation_and_nominal_home_lengths() -> None:
    b = build(load_scenario(overrides=["as_built.mode=exact", "as_built.deviation.c=0.06",
                                       "as_built.deviation.d=-0.05",
                                       "sensors.home_lengths=nominal"]))
    np.testing.assert_allclose(b.true.kin, [2.16 * 1.06, 1.8 * 0.95], rtol=1e-14)
    assert b.as_built.deviation == pytest.approx({"c": 0.06, "d": -0.05, "m": 0.0})
    # a lab that did not measure: the nominal model's lengths at the homing pose
    nom_q = b.robot.actuator_positions(b.x_home, b.robot.nominal_parameters())
    np.testing.assert_allclose(b.q_home, nom_q, atol=1e-12)


@pytest.mark.parametrize(("sets", "needle"), [
    (["as_built.mode=drawnn"], "as_built.mode='drawnn' not allowed; allowed: drawn, exact, none"),
    (["as_built.kinematic=0.3"], "as_built.kinematic=0.3 out of range: allowed [0, 0.2]"),
    (["sensors.home_error_m=-1"], "sensors.home_error_m=-1 out of range"),
    (["sensors.home_lengths=guessed"], "sensors.home_lengths='guessed' not allowed"),
    (["as_built.mode=exact", "as_built.deviation.q=0.1"], "unknown parameter(s) ['q']"),
])
def test_bad_as_built_settings_are_refused(sets: list[str], needle: str) -> None:
    with pytest.raises(ScenarioError) as exc:
        build(load_scenario(overrides=sets))
    assert needle in str(exc.value)


def test_default_run_tracks_the_robot_as_built_and_names_the_deviation(tmp_path: Path) -> None:
    s = _run(tmp_path)
    assert s["faults"] == []
    assert max(s["steady_rms_error"]) <= 1e-4, s["steady_rms_error"]  # 0.1 mm per axis
    assert max(s["max_error"]) <= 1e-2
    assert set(s["deviation"]) == {"c", "d", "m"}
    assert abs(s["deviation"]["c"]) <= 0.02 and abs(s["deviation"]["m"]) <= 0.10
    assert len(s["home_length_errors_m"]) == 3
    assert s["true_parameters"]["c"] == pytest.approx(2.16 * (1 + s["deviation"]["c"]))


def test_the_nominal_law_is_at_least_ten_times_worse_on_the_robot_as_built(
        tmp_path: Path) -> None:
    adaptive = _run(tmp_path, name="a")
    fixed = _run(tmp_path, "controller=nominal", name="n")
    assert fixed["faults"] == []
    ratio = np.asarray(fixed["steady_rms_error"]) / np.asarray(adaptive["steady_rms_error"])
    assert np.all(ratio >= 10), ratio


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_default_run_over_ten_seeds(tmp_path: Path, seed: int) -> None:
    """Must show: steady RMS ≤ 0.1 mm per axis, peak ≤ 10 mm, no fault, seeds 0–9."""
    s = _run(tmp_path, f"seed={seed}")
    assert s["faults"] == []
    assert max(s["steady_rms_error"]) <= 1e-4, (seed, s["steady_rms_error"])
    assert max(s["max_error"]) <= 1e-2, (seed, s["max_error"])


def test_a_described_robot_is_built_off_its_anchors_by_millimetres() -> None:
    scn = load_scenario(robot=str(ROBOTS / "planar4.yaml"))
    b = build(scn)
    nom = b.robot.nominal_parameters()
    off = np.abs(b.true.kin - nom.kin)
    assert np.all(off <= 5e-3 + 1e-12) and np.any(off > 1e-4)
    a_plant = b.plant_robot.anchors(b.plant_params.kin)
    a_nom = b.robot.anchors(nom.kin)
    assert np.max(np.abs(a_plant - a_nom)) <= 5e-3 + 1e-12
    np.testing.assert_array_equal(b.law.theta_k0, nom.kin)  # estimates start at nominal
    assert abs(b.true.dyn[0] / nom.dyn[0] - 1) <= 0.10
