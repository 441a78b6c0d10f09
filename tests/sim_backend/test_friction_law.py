"""The friction terms in closed loop on the simulated robot as built (docs/paper/friction.md):
Theorem 1 with and without them against drive-train friction at each drum (joint) and the
end effector's static friction, per robot kind. The controller is told nothing about the
plant's friction (its estimates start at 0)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from paradapt.experiment import build, run_built
from paradapt.scenario import load_scenario

ROBOTS = Path(__file__).resolve().parents[2] / "paradapt" / "robots"


def _run(tmp_path: Path, name: str, sets: list[str], robot: str | None = None) -> dict:
    scn = load_scenario(robot=robot, overrides=sets)
    return run_built(build(scn), tmp_path / name)


def _ratio(tmp_path: Path, sets: list[str], friction_sets: list[str],
           robot: str | None = None) -> tuple[dict, dict, list[float]]:
    without = _run(tmp_path, "without", sets, robot)
    with_ = _run(tmp_path, "with", [*sets, "controller=theorem1_friction", *friction_sets],
                 robot)
    assert without["faults"] == [] and with_["faults"] == []
    ratio = [a / b for a, b in zip(without["steady_rms_error"], with_["steady_rms_error"],
                                   strict=True)]
    return without, with_, ratio


@pytest.mark.slow
def test_kamal_drive_friction_2n_5ns_per_m(tmp_path: Path) -> None:
    """F_c = 2 N and F_v = 5 N·s/m at each drum, 20 s, seed 0: Theorem 1 93 / 42 mm steady
    RMS; with the friction terms (the Kamal-ol-molk's defaults: gains 10 / 100, gradient
    filter 0.1 s, boost 10, the per-cable least-squares gain) 0.16 / 0.17 mm, peak 6.8 /
    7.4 mm (the start of motion, before the estimates have learnt), no fault: at most
    0.3 mm and 10 mm, at least 10x better; every estimate within 25 % of the plant's
    value at the end (summary.json → friction; they are within 2 %)."""
    plant = ["plant.drive_coulomb=2", "plant.drive_viscous=5"]
    without, with_, ratio = _ratio(tmp_path, plant, [])
    assert min(ratio) >= 10.0, ratio
    assert max(with_["steady_rms_error"]) <= 0.3e-3, with_["steady_rms_error"]
    assert max(with_["max_error"]) <= 10e-3, with_["max_error"]  # 40 mm without the boost
    fr = with_["friction"]
    assert fr["terms"] == ["drive"]
    for name, est in fr["estimates"].items():
        true = fr["plant"][name]
        assert abs(est - true) <= 0.25 * true, (name, est, true)


@pytest.mark.slow
def test_kamal_drive_friction_5n(tmp_path: Path) -> None:
    """F_c = 5 N and F_v = 5 N·s/m at each drum, 20 s, seed 0, the defaults: steady RMS
    0.61 / 0.19 mm, at most 1 mm, no fault; the Coulomb estimates within 3 % of 5 N."""
    s = _run(tmp_path, "5n", ["plant.drive_coulomb=5", "plant.drive_viscous=5",
                              "controller=theorem1_friction"])
    assert s["faults"] == [] and max(s["steady_rms_error"]) <= 1.0e-3, s["steady_rms_error"]
    est = s["friction"]["estimates"]
    assert all(abs(est[f"coulomb_{i}"] - 5.0) <= 0.15 for i in (1, 2, 3)), est


def test_kamal_drive_friction_short_run(tmp_path: Path) -> None:
    """The same friction, 6 s (the last 5 s are the steady window), gains 20 and 200 (with
    the scenario's filter and boost): the terms already cut the steady RMS by more than
    10x on both axes (94 / 41 mm against 1.8 / 1.7 mm)."""
    plant = ["plant.drive_coulomb=2", "plant.drive_viscous=5", "duration_s=6"]
    _, _, ratio = _ratio(tmp_path, plant, ["friction.gamma_coulomb=20",
                                           "friction.gamma_viscous=200"])
    assert min(ratio) >= 10.0, ratio


def test_the_log_carries_the_friction_estimates_the_law_has_on(tmp_path: Path) -> None:
    """log.csv gets one ``est_*`` column per friction estimate of the terms on (their
    history, for plotting convergence); the last row is the summary's; a law without
    the terms logs none."""
    import numpy as np

    from hal.runlog import read_log

    plant = ["plant.drive_coulomb=2", "duration_s=1"]
    s = _run(tmp_path, "with", [*plant, "controller=theorem1_friction", "friction.inertia=true"])
    log = read_log(tmp_path / "with" / "log.csv")
    names = [f"{b}_{i}" for b in ("coulomb", "viscous", "inertia") for i in (1, 2, 3)]
    assert [c for c in log if c.startswith("est_") and c[4:] in names] == [f"est_{n}" for n in names]
    assert "est_static_x" not in log  # the static term is off
    for n in names:
        assert log[f"est_{n}"][-1] == pytest.approx(s["friction"]["estimates"][n], abs=1e-8)
    # from 0 at the start, learning once the reference moves (the hold ends at 0.5 s)
    assert log["est_coulomb_1"][0] == 0.0 and np.max(log["est_coulomb_1"]) > 0.0
    _run(tmp_path, "without", plant)
    assert not [c for c in read_log(tmp_path / "without" / "log.csv") if "coulomb" in c]
    # under the composite term for elastic cables (a law wrapping the friction law)
    s = load_scenario(path=ROBOTS.parent / "scenarios" / "kamal_lab.yaml", overrides=[
        "controller=theorem1_friction", "composite.gain_n_s_per_m=1000", "duration_s=0.6"])
    comp = run_built(build(s), tmp_path / "composite")
    log = read_log(tmp_path / "composite" / "log.csv")
    assert comp["faults"] == [] and log["est_coulomb_3"][-1] == pytest.approx(
        comp["friction"]["estimates"]["coulomb_3"], abs=1e-8)


@pytest.mark.slow
def test_kamal_without_plant_friction_the_terms_invent_little(tmp_path: Path) -> None:
    """No friction on the plant, seed 0: the default run with the friction terms on is
    within 1.2x of Theorem 1's steady RMS (0.060 / 0.068 mm against 0.055 / 0.066 mm: the
    gradient filter keeps the camera's noise from driving the estimates; without it 4.3x /
    1.8x, docs/paper/friction.md), and the estimates stay below 0.02 N (N·s/m; they end
    below 0.01)."""
    plain, with_, ratio = _ratio(tmp_path, [], [])
    worse = [1.0 / r for r in ratio]
    assert max(worse) <= 1.2, (worse, plain["steady_rms_error"], with_["steady_rms_error"])
    assert max(with_["friction"]["estimates"].values()) < 0.02, with_["friction"]


@pytest.mark.slow
def test_remark2_static_friction_cuts_the_steady_rms_more_than_2x(tmp_path: Path) -> None:
    """F_s = 0.1 N per axis at the end effector (the lab preset's), 20 s, seed 0: Theorem 1
    0.544 / 0.267 mm; with Remark 2's F̂_s sgn(Ẋ) terms (friction.static, no drive terms)
    0.058 / 0.076 mm."""
    _, with_, ratio = _ratio(tmp_path, ["plant.static_friction=0.1"],
                             ["friction.drive=false", "friction.static=true"])
    assert min(ratio) >= 2.0, ratio
    est = with_["friction"]["estimates"]
    assert sorted(est) == ["static_x", "static_y"]
    assert all(0.075 <= v <= 0.125 for v in est.values()), est


@pytest.mark.slow
def test_described_planar_robot_drive_friction(tmp_path: Path) -> None:
    """planar4 (4 cables, 3 axes), 2 N of Coulomb friction at each drum, 10 s, gain 100:
    steady RMS 3.4 / 1.9 / 4.2 mm without the terms, 0.73 / 0.42 / 1.27 mm with them."""
    _, _, ratio = _ratio(tmp_path, ["plant.drive_coulomb=2", "duration_s=10"],
                         ["friction.gamma_coulomb=100"], str(ROBOTS / "planar4.yaml"))
    assert min(ratio) >= 2.5, ratio


@pytest.mark.slow
def test_described_spatial_robot_drive_friction(tmp_path: Path) -> None:
    """spatial8 (8 cables, 6 axes), 2 N of Coulomb friction at each drum, 10 s, gain 100:
    the terms cut the steady RMS 1.7-2.1x on every axis (2.6 → 1.24 mm on x)."""
    _, _, ratio = _ratio(tmp_path, ["plant.drive_coulomb=2", "duration_s=10"],
                         ["friction.gamma_coulomb=100"], str(ROBOTS / "spatial8.yaml"))
    assert min(ratio) >= 1.6, ratio


@pytest.mark.slow
def test_diamond_joint_friction(tmp_path: Path) -> None:
    """ARAS-Diamond, 0.05 N·m of Coulomb friction at each joint (2.5 % of its 2 N·m limit),
    10 s: 0.50 / 0.63 mrad without the terms, 0.19 / 0.23 mrad with them (the shipped
    scenario's friction gains: 10, no viscous term beyond the model's own F_v)."""
    _, with_, ratio = _ratio(tmp_path, ["plant.drive_coulomb=0.05", "duration_s=10"], [],
                             "diamond")
    assert min(ratio) >= 2.0, ratio
    assert all(0.0 < v for k, v in with_["friction"]["estimates"].items()
               if k.startswith("coulomb")), with_["friction"]


@pytest.mark.slow
def test_lab_preset_with_identified_drive_trains_meets_half_a_millimetre(tmp_path: Path) -> None:
    """The lab preset (every effect on), seed 0, with the drive and inertia terms starting at
    values a lab's identification of its drive trains would give, each 10 % below the
    plant's (friction.*_nominal: 1.8 N, 4.5 N·s/m, 1.0 kg; the plant's 2 N, 5 N·s/m,
    1.11 kg): steady RMS 0.36 / 0.23 mm, peak 6.3 / 2.7 mm, no fault (Theorem 1 alone:
    100 / 48 mm; the terms from zero: 0.8-1.2 mm)."""
    scn = load_scenario(path=ROBOTS.parent / "scenarios" / "kamal_lab.yaml", overrides=[
        "controller=theorem1_friction", "friction.inertia=true", "friction.coulomb_nominal=1.8",
        "friction.viscous_nominal=4.5", "friction.inertia_nominal=1.0"])
    s = run_built(build(scn), tmp_path / "lab")
    assert s["faults"] == []
    assert max(s["steady_rms_error"]) <= 0.5e-3, s["steady_rms_error"]
    assert max(s["max_error"]) <= 10e-3, s["max_error"]


def test_nominal_values_one_per_actuator(tmp_path: Path) -> None:
    """A list of nominal values gives each actuator its own start and box centre; a list of
    the wrong length, an empty one or a value out of range is refused, naming the key."""
    from paradapt.scenario import ScenarioError

    s = _run(tmp_path, "list", ["controller=theorem1_friction", "duration_s=0.3",
                                "friction.coulomb_nominal=[1.8, 2.0, 2.2]",
                                "friction.viscous_nominal=4", "friction.coulomb_box=0.5"])
    init = s["friction"]["initial_estimates"]
    assert [init[f"coulomb_{i}"] for i in (1, 2, 3)] == [1.8, 2.0, 2.2]
    assert [init[f"viscous_{i}"] for i in (1, 2, 3)] == [4.0] * 3
    assert all(1.8 - 0.5 - 1e-12 <= s["friction"]["estimates"][f"coulomb_{i}"] <= 2.2 + 0.5
               for i in (1, 2, 3))
    for value, needle in (("[1.8, 2.0]", "has 2 values; the robot has 3 actuators"),
                          ("[]", "friction.coulomb_nominal=[]: allowed: a number, or one"),
                          ("[1.8, -2.0, 1.0]", "friction.coulomb_nominal[1]=-2.0 out of range")):
        with pytest.raises((ScenarioError, ValueError), match=re.escape(needle)):
            build(load_scenario(overrides=["controller=theorem1_friction",
                                           f"friction.coulomb_nominal={value}"]))
    with pytest.raises(ValueError, match=re.escape("friction.static_nominal=[0.1] has 1 values; "
                                                   "the robot has 2 task axes")):
        build(load_scenario(overrides=["controller=theorem1_friction", "friction.static=true",
                                       "friction.static_nominal=[0.1]"]))


@pytest.mark.parametrize("sets,needle", [
    (["controller=theorem1_friction", "friction.drive=false"],
     "controller theorem1_friction needs a friction term on"),
    (["friction.rate=bogus"], "friction.rate='bogus' not allowed; allowed: desired, observer"),
    (["friction.drive=3"], "friction.drive=3: allowed: true or false"),
    (["friction.gamma_coulomb=-1"], "friction.gamma_coulomb=-1 out of range: allowed [0, 1e+06]"),
    (["friction.width=0"], "friction.width=0 out of range: allowed [1e-06, 1]"),
])
def test_bad_friction_settings_are_refused_before_anything_runs(tmp_path: Path, capsys,  # noqa: ANN001
                                                                sets: list[str],
                                                                needle: str) -> None:
    from paradapt.cli import main

    argv = ["run", "--out", str(tmp_path / "x"), "--quiet"]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 2
    assert needle in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
