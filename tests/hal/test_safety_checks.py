"""Supervisor checks: sustained saturation, limits per axis kind, start checks.

* A tension (torque) bound that clips most cycles ends in a safe stop naming the count
  (``safety.saturated_cycles``) on the Kamal-ol-molk, the ARAS-Diamond and a described
  robot; with the count off the Kamal-ol-molk run goes on silently with its estimates
  frozen (what the stop is for).
* ``safety.max_error_m`` / ``_rad``: metres and radians apart; the old single key is read
  on robots whose axes are of one kind and refused, naming the new keys, on the others.
* The first camera frame against the homing pose, and a start-up identification outside
  its projection box: both refuse the run with the figures.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml

from control.robots.base import ParameterSet
from hal.supervisor import SafetyConfig, Supervisor
from paradapt.experiment import build, run_built
from paradapt.scenario import ScenarioError, default_file, load_scenario
from tests.robots.conftest import PLANAR4, SPATIAL8

#: the simulated robot is its description, the home lengths exact, the estimates 10 % off
AS_DESCRIBED = ["as_built.mode=none", "sensors.home_lengths=exact", "initial_error.c=0.1",
                "initial_error.d=-0.1", "initial_error.m=0.1"]


def _faults(summary: dict) -> list[str]:
    return list(summary["faults"])


def _fault_time(fault: str) -> float:
    return float(fault.split("t=")[1].split(" s")[0])


# --- sustained saturation ------------------------------------------------------------
def _sup(n: int, **kw: object) -> Supervisor:
    return Supervisor(SafetyConfig((2.0,) * 3, (80.0,) * 3, (80.0,) * 3, (2.0,) * 3,
                                   saturated_cycles=n, **kw))  # type: ignore[arg-type]


def test_count_trips_after_the_limit_when_every_cycle_clips() -> None:
    sup = _sup(10)
    reasons = [sup.check_feasible(True, 1) for _ in range(11)]
    assert reasons[:10] == [""] * 10
    assert reasons[10].startswith("sustained saturation: the command was clipped or "
                                  "infeasible in 11 of the last 11 cycles (100.0 %), count 11 "
                                  "above safety.saturated_cycles = 10")


@pytest.mark.parametrize("period,clipped,trips", [
    (4, 3, True),    # 75 %: net +0.5 a cycle
    (5, 3, True),    # 60 %
    (2, 1, False),   # 50 %: never
    (3, 1, False),   # 33 % (the 4 N Kamal-ol-molk run holds 33 % of its cycles)
])
def test_count_trips_on_most_cycles_clipped_not_on_a_minority(period: int, clipped: int,
                                                              trips: bool) -> None:
    sup = _sup(100)
    reason = ""
    for k in range(5000):
        reason = sup.check_feasible(True, 1 if k % period < clipped else 0)
        if reason:
            break
    assert bool(reason) == trips
    if trips:
        assert "above safety.saturated_cycles = 100" in reason


def test_infeasible_cycles_and_the_supervisors_own_clip_count_too() -> None:
    sup = _sup(3)
    assert [sup.check_feasible(False) for _ in range(3)] == [""] * 3
    assert "sustained saturation" in sup.check_feasible(False)
    sup = _sup(3)
    for _ in range(4):
        out, _ = sup.limit([100.0, 5.0, 5.0])  # clipped by the supervisor, not by the law
        reason = sup.check_feasible(True, 0)
    assert out == [80.0, 5.0, 5.0] and "sustained saturation" in reason
    off = _sup(0)
    assert all(off.check_feasible(False, 3) == "" for _ in range(5000))


def test_a_frozen_adaptation_only_lets_the_count_rise() -> None:
    """One clipped cycle in ten, the nine after it held (freeze with a hold): the
    estimates never move, so the count never falls and the run stops after 11 clipped
    cycles (limit 10); the same clipping with the other cycles adapting never stops."""
    sup = _sup(10)
    reason = ""
    for k in range(5000):
        clip = k % 10 == 0
        reason = sup.check_feasible(True, int(clip), held=not clip)
        if reason:
            break
    assert k == 100 and "in 11 of the last 101 cycles" in reason
    sup = _sup(10)
    assert all(sup.check_feasible(True, int(k % 10 == 0)) == "" for k in range(5000))


def test_kamal_three_newton_bound_ends_in_a_safe_stop_naming_the_count(
        tmp_path: Path) -> None:
    """With the tension bound at 3 N (paper start) 78.5 % of the cycles clip, the
    frozen estimates never move and the run used to end with no fault."""
    # the experiment that found it: the robot as described, exact home lengths, the
    # estimates 10 % off
    over = ["startup.mode=paper", "effort.u_max=3", "effort.limit_hi=3", "duration_s=4",
            *AS_DESCRIBED]
    s = run_built(build(load_scenario("kamal", overrides=over)), tmp_path / "on")
    (fault,) = _faults(s)
    assert "sustained saturation: the command was clipped or infeasible in" in fault
    assert "above safety.saturated_cycles = 1000" in fault
    assert 1.0 < _fault_time(fault) < 1.5
    # with the stop off the same run goes on to the end without a fault, clipped in most
    # cycles and its estimates where they started: the silent lock-up the stop prevents
    off = run_built(build(load_scenario("kamal", overrides=[*over, "safety.saturated_cycles=0"])),
                    tmp_path / "off")
    assert _faults(off) == []
    assert off["saturations"] > 0.7 * 4000
    assert off["estimates"]["c"] == pytest.approx(2.16 * 1.1, rel=1e-9)


def test_diamond_torque_bound_ends_in_a_safe_stop_naming_the_count(tmp_path: Path) -> None:
    """0.45 N·m on both joints: the bound clips in most cycles; max_error_rad is opened so
    that the tracking-error stop (which ends the same run at the default limit) does not
    come first."""
    over = ["effort.limit_lo=-0.45", "effort.limit_hi=0.45", "effort.u_min=-0.45",
            "effort.u_max=0.45", "duration_s=7", "safety.max_error_rad=3.14"]
    s = run_built(build(load_scenario("diamond", overrides=over)), tmp_path)
    (fault,) = _faults(s)
    assert "sustained saturation" in fault and "safety.saturated_cycles = 1000" in fault


def test_described_robot_tension_bound_ends_in_a_safe_stop_naming_the_count(
        tmp_path: Path) -> None:
    """planar4 with the tensions bounded at 40 N and a 50 N load from t = 1 s: no tensions
    in the bound realise the wrench (40 N is still realised, at the bound, on the robot as
    built); with the consecutive-infeasibility stop off and the tracking-error limit
    opened, the saturation count ends the run one second later."""
    over = ["duration_s=3", "effort.u_max=40", "effort.limit_hi=40", "safety.max_error_m=0.5",
            "disturbance={t_s: 1.0, wrench: [0.0, -50.0, 0.0]}", "safety.infeasible_cycles=0"]
    s = run_built(build(load_scenario(robot=str(PLANAR4), overrides=over)), tmp_path)
    (fault,) = _faults(s)
    assert "sustained saturation" in fault and "safety.saturated_cycles = 1000" in fault
    assert 1.9 < _fault_time(fault) < 2.2


def test_saturated_cycles_is_checked() -> None:
    with pytest.raises(ScenarioError, match=r"safety.saturated_cycles=-1 out of range: allowed "
                                            r"integer \[0, 1000000\] cycles \(0: off\)"):
        load_scenario("kamal", overrides=["safety.saturated_cycles=-1"])
    assert build(load_scenario("kamal")).supervisor.cfg.saturated_cycles == 1000


# --- limits per axis kind ----------------------------------------------------------------
def test_max_error_applies_per_axis_kind() -> None:
    sup = Supervisor(SafetyConfig((0.0,) * 4, (1.0,) * 4, (1.0,) * 4, (0.0,) * 4,
                                  max_error=(0.1, 0.1, 0.05), axis_units=("m", "m", "rad")))
    x = (0.0, 0.0, 0.0)
    assert sup.check_state(x, (0.07, -0.09, 0.04)) == ""
    assert sup.check_state(x, (0.0, 0.0, 0.07)) == (
        "tracking error 0.07 rad on axis 3 above the limit 0.05 rad (safety.max_error_rad)")
    assert sup.check_state(x, (0.0, -0.11, 0.0)) == (
        "tracking error -0.11 m on axis 2 above the limit 0.1 m (safety.max_error_m)")


def test_described_spatial_robot_gets_metres_and_radians_apart() -> None:
    b = build(load_scenario(robot=str(SPATIAL8), overrides=[
        "duration_s=1", "safety.max_error_m=0.3", "safety.max_error_rad=0.1"]))
    assert b.supervisor.cfg.axis_units == ("m", "m", "m", "rad", "rad", "rad")
    assert b.supervisor.cfg.max_error == (0.3, 0.3, 0.3, 0.1, 0.1, 0.1)


def test_old_single_max_error_is_read_on_one_kind_robots(tmp_path: Path) -> None:
    for robot, key in (("kamal", "max_error_m"), ("diamond", "max_error_rad")):
        data = yaml.safe_load(default_file(robot).read_text())
        saf = data["safety"]
        for k in ("max_error_m", "max_error_rad", "start_tolerance_m", "start_tolerance_rad",
                  "saturated_cycles"):
            saf.pop(k)
        saf["max_error"] = 0.123
        path = tmp_path / f"{robot}.yaml"
        path.write_text(yaml.safe_dump(data))
        scn = load_scenario(path=path)
        assert scn.safety[key] == 0.123 and "max_error" not in scn.safety
        assert load_scenario(robot, overrides=["safety.max_error=0.2"]).safety[key] == 0.2
        data["safety"][key] = 0.3
        path.write_text(yaml.safe_dump(data))
        with pytest.raises(ScenarioError, match=f"safety.max_error and safety.{key} are both "
                                                f"given: give safety.{key} only"):
            load_scenario(path=path)


def test_old_single_max_error_is_refused_on_a_robot_with_both_kinds() -> None:
    with pytest.raises(ScenarioError, match=r"safety.max_error is no longer accepted on robot "
                                            r".*spatial8.yaml.*: one value applied to metres and "
                                            r"radians alike; give safety.max_error_m \(position "
                                            r"axes, m\) and safety.max_error_rad"):
        load_scenario(robot=str(SPATIAL8), overrides=["safety.max_error=0.749"])


# --- start checks --------------------------------------------------------------------------
def test_first_camera_frame_far_from_home_is_refused_with_both_poses() -> None:
    sup = Supervisor(SafetyConfig((2.0,) * 3, (80.0,) * 3, (80.0,) * 3, (2.0,) * 3,
                                  home_pose=(1.08, 0.9), start_tolerance=(0.01, 0.01),
                                  axis_units=("m", "m")))
    reason = sup.check_camera(0.0, 0.0, (1.08, 0.925))
    assert reason == ("start check: the first camera frame [1.08, 0.925] is 0.025 m from the "
                      "homing pose [1.08, 0.9] on axis 2, above the tolerance 0.01 m "
                      "(safety.start_tolerance_m); check the camera calibration and the "
                      "homing before running")
    ok = Supervisor(dataclasses.replace(sup.cfg))
    assert ok.check_camera(0.0, None, None) == ""  # no frame yet: nothing to compare
    assert ok.check_camera(0.01, 0.01, (1.085, 0.895)) == ""
    assert ok.check_camera(0.02, 0.02, (1.5, 0.5)) == ""  # only the first frame is compared


def test_run_whose_camera_disagrees_with_the_homing_pose_stops_before_any_effort(
        tmp_path: Path) -> None:
    """The homing pose the supervisor holds 3 cm away from where the simulated platform
    (and so its camera) is: the run stops in its first cycle, before a command."""
    b = build(load_scenario("kamal", overrides=["duration_s=1"]))
    home = tuple(float(v) for v in b.x_home)
    shifted = (home[0] + 0.03, home[1])
    sup = Supervisor(dataclasses.replace(b.supervisor.cfg, home_pose=shifted))
    s = run_built(dataclasses.replace(b, supervisor=sup), tmp_path)
    (fault,) = _faults(s)
    assert fault.startswith("t=0.000 s: start check: the first camera frame [")
    assert f"from the homing pose [{shifted[0]:.6g}, {shifted[1]:.6g}] on axis 1" in fault
    assert "above the tolerance 0.01 m (safety.start_tolerance_m)" in fault
    assert b.supervisor.cfg.home_pose == home  # the real homing pose: the default run passes


def _kamal_at_home(scale: float):  # noqa: ANN202
    # the frame `scale` times its description on the simulated robot, home lengths exact
    dev = scale - 1.0
    b = build(load_scenario("kamal", overrides=[
        "duration_s=1", "sensors.home_lengths=exact", "as_built.mode=exact",
        f"as_built.deviation={{c: {dev!r}, d: {dev!r}}}"]))
    from control.types import Measurement, Reference

    nom = b.robot.nominal_parameters()
    true = ParameterSet(kin=np.asarray(nom.kin) * scale, dyn=np.asarray(nom.dyn))
    x = np.asarray(b.x_home)
    q = b.robot.actuator_positions(x, true)
    meas = Measurement(0.0, tuple(x), tuple(q))
    ref = Reference(*(np.asarray(v[0]) for v in b.ref))
    return b, meas, ref, true


def test_identification_outside_its_box_is_refused_not_clamped() -> None:
    """The frame 25 % larger than described (box ± 15 %): the identification finds it and
    the run is refused with the values and the box."""
    b, meas, ref, _ = _kamal_at_home(1.25)
    with pytest.raises(ValueError) as err:
        b.law.init_state(0.0, b.period_s, meas, ref)
    msg = str(err.value)
    assert msg.startswith("start check: the start-up identification at the homing pose gave "
                          "c = 2.7 m outside [1.836, 2.484]; d = 2.25 m outside [1.53, 2.07]")
    assert "widen projection.kinematic" in msg
    b, meas, ref, _ = _kamal_at_home(1.05)  # 5 % off: inside the box, taken as found
    st = b.law.init_state(0.0, b.period_s, meas, ref)
    np.testing.assert_allclose(st.theta_k, (2.16 * 1.05, 1.8 * 1.05), rtol=1e-5)


def test_run_with_identification_outside_its_box_stops_before_any_effort(
        tmp_path: Path) -> None:
    b, _, _, _ = _kamal_at_home(1.25)
    s = run_built(b, tmp_path)
    (fault,) = _faults(s)
    assert fault.startswith("t=0.000 s: controller: start check: the start-up identification "
                            "at the homing pose gave c = 2.70")  # the encoders' resolution
    assert "m outside [1.836, 2.484]; d = 2.2" in fault and "m outside [1.53, 2.07]" in fault
