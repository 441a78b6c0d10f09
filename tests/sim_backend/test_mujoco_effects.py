"""The plant effects on the MuJoCo plant against the own plant's (``plant.engine: mujoco``
with ``plant.*`` effects on).

Open loop: the tensions of a 2 s closed-loop run on the own plant with the effect on are
replayed on both plants with that effect; the platform positions and the encoder readings
(the drums, with elastic cables) agree within a bound per effect. MuJoCo models each
effect in its own terms (a winch slide joint with an elastic tendon, ``frictionloss`` and
``damping``, a ``filter`` actuator, the platform's mass), the own plant by its
equations (sim_backend/effects.py), so the bounds say what separates them:

* elastic cables with drums, viscous friction, wrenches, the payload: 0.1 mm — the own
  plant's linearly implicit Euler step is first order (MuJoCo: RK4 at the same step);
* dry friction (drive train, end effector) and the torque lag: 1 mm — MuJoCo's friction is
  a stiff soft constraint that sticks, the own plant's F_c·tanh(v/1 mm/s) creeps below
  v_ε; the own plant holds the lagged effort over a substep, MuJoCo integrates the
  actuator's activation;
* the lab preset (every effect on): 1 mm.

Closed loop: Theorem 1 on the lab preset gives the same steady RMS on both plants within
1.5x (slow). Skipped only without the ``mujoco`` package (the test extra installs it).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hal.runlog import read_log
from paradapt.experiment import build, holding_efforts, plant_effects, run_built
from paradapt.scenario import ScenarioError, load_scenario
from sim_backend.engines import make_plant

mujoco = pytest.importorskip("mujoco", reason="plant.engine: mujoco needs the mujoco package")

from sim_backend.mujoco_plant import MujocoPlant  # noqa: E402

LAB = Path(__file__).resolve().parents[2] / "paradapt" / "scenarios" / "kamal_lab.yaml"
ELASTIC = ["plant.cable_ea_n=2e4", "plant.cable_damping_s=2e-4",
           "plant.cable_extra_length_m=0.3", "plant.drum_inertia_kgm2=1e-3"]
SMOOTH_M = 1e-4
DRY_M = 1e-3
#: effect -> (--set overrides on the default Kamal-ol-molk scenario, bound on positions, m)
CASES = {
    "elastic_cables_and_drums": (ELASTIC, SMOOTH_M),
    "drive_viscous": (["plant.drive_viscous=5"], SMOOTH_M),
    "drums_and_drive_viscous": ([*ELASTIC, "plant.drive_viscous=5"], SMOOTH_M),
    "wrench": (["plant.wrench.t_s=0.2", "plant.wrench.step=[0.1,-0.1]",
                "plant.wrench.sinusoid=[0.05,0.05]", "plant.wrench.noise=[0.05,0.05]"], SMOOTH_M),
    "payload": (["plant.payload.mass_kg=0.025", "plant.payload.t_s=1.0"], SMOOTH_M),
    "drive_coulomb": (["plant.drive_coulomb=2"], DRY_M),
    "drums_and_drive_coulomb": ([*ELASTIC, "plant.drive_coulomb=2"], DRY_M),
    "torque_lag_and_step": (["plant.torque_bandwidth_hz=100", "plant.torque_step=0.08"], DRY_M),
    "static_friction": (["plant.static_friction=0.1"], DRY_M),
    "lab": ([], DRY_M),
}


def _replay(name: str, sets: list[str], out: Path, seconds: float = 2.0) -> dict[str, float]:
    """Run ``seconds`` closed loop on the own plant with the effect, replay its tensions on
    both plants: the largest position and encoder differences and the motion."""
    scn = (load_scenario(path=LAB, duration_s=seconds) if name == "lab"
           else load_scenario(robot="kamal", duration_s=seconds, overrides=sets))
    b = build(scn)
    summary = run_built(b, out)
    assert summary["faults"] == []
    log = read_log(out / "log.csv")
    efforts = np.column_stack([log[f"u{i}_n"] for i in (1, 2, 3)])
    eff, u0 = plant_effects(b), holding_efforts(b)
    assert eff is not None and eff.any
    plants = [make_plant(b.plant_robot, b.plant_params, b.x_home, substep_s=scn.plant_substep_s,
                         engine=e, effects=eff, initial_efforts=u0) for e in ("paradapt", "mujoco")]
    own, mjp = plants
    assert isinstance(mjp, MujocoPlant) and mjp.substep_s == own.substep_s
    res = {"x": 0.0, "q": 0.0, "moved": 0.0}
    for u in efforts:
        for p in plants:
            p.set_efforts(u)
            p.advance(b.period_s)
        res["x"] = max(res["x"], float(np.max(np.abs(np.subtract(own.x, mjp.x)))))
        res["q"] = max(res["q"], float(np.max(np.abs(np.subtract(own.actuator_tuple(),
                                                                 mjp.actuator_tuple())))))
        res["moved"] = max(res["moved"], float(np.max(np.abs(np.subtract(own.x, b.x_home)))))
    return res


@pytest.mark.parametrize("name", list(CASES))
def test_open_loop_replay_agrees_with_the_own_plant(name: str, tmp_path: Path) -> None:
    sets, bound = CASES[name]
    res = _replay(name, sets, tmp_path)
    print(f"\n{name}: positions {res['x'] * 1e3:.4f} mm, encoders {res['q'] * 1e3:.4f} mm apart; "
          f"moved {res['moved'] * 1e3:.1f} mm (bound {bound * 1e3:g} mm)")  # the docs' figures
    assert res["moved"] > 0.05, res  # the replay moves the robot by centimetres
    assert res["x"] <= bound and res["q"] <= 2 * bound, res


def test_the_effects_change_the_motion_beyond_the_bounds(tmp_path: Path) -> None:
    """The bounds can fail: the same replay of the lab preset's tensions on the rigid
    MuJoCo plant (no effects) is centimetres away from the own plant with the effects."""
    b = build(load_scenario(path=LAB, duration_s=1.0))
    run_built(b, tmp_path)
    log = read_log(tmp_path / "log.csv")
    efforts = np.column_stack([log[f"u{i}_n"] for i in (1, 2, 3)])
    own = make_plant(b.plant_robot, b.plant_params, b.x_home, engine="paradapt",
                     effects=plant_effects(b), initial_efforts=holding_efforts(b))
    rigid = make_plant(b.plant_robot, b.plant_params, b.x_home, engine="mujoco")
    worst = 0.0
    for u in efforts:
        for p in (own, rigid):
            p.set_efforts(u)
            p.advance(b.period_s)
        worst = max(worst, float(np.max(np.abs(np.subtract(own.x, rigid.x)))))
    assert worst > 10 * DRY_M, worst


def test_winch_encoders_read_the_drum_and_the_cable_starts_prestretched() -> None:
    """With elastic cables the encoder reads the drum (the geometric length less the
    stretch T/k), the tension at rest is the initial effort, and the lag starts there."""
    scn = load_scenario(robot="kamal", overrides=[*ELASTIC, "plant.torque_bandwidth_hz=100"])
    b = build(scn)
    eff, u0 = plant_effects(b), np.asarray(holding_efforts(b))
    mjp = make_plant(b.plant_robot, b.plant_params, b.x_home, engine="mujoco", effects=eff,
                     initial_efforts=u0)
    q = np.asarray(b.plant_robot.actuator_positions(np.asarray(b.x_home), b.plant_params))
    k = eff.cable_ea_n / (np.asarray(mjp.actuator_tuple()) + eff.cable_extra_length_m)
    assert np.asarray(mjp.actuator_tuple()) == pytest.approx(q - u0 / k, abs=1e-9)
    assert np.asarray(mjp.tensions) == pytest.approx(u0, rel=1e-9)
    assert np.asarray(mjp.efforts) == pytest.approx(u0, abs=1e-12)
    mjp.set_efforts(u0 + 10.0)  # the lag: 1 − e^{−1} of a step after one time constant
    tau = 1.0 / (2 * math.pi * eff.torque_bandwidth_hz)
    mjp.advance(tau)
    assert np.asarray(mjp.efforts) - u0 == pytest.approx(10.0 * (1 - math.exp(-1)), rel=1e-3)


def test_winch_dry_friction_holds_a_small_imbalance() -> None:
    """The winch joint's frictionloss holds the drum under a pull below its friction (the
    drum's inertia in the body's mass keeps MuJoCo's friction constraint at full strength)."""
    scn = load_scenario(robot="kamal", overrides=[*ELASTIC, "plant.drive_coulomb=2"])
    b = build(scn)
    eff, u0 = plant_effects(b), np.asarray(holding_efforts(b))
    held, free = (make_plant(b.plant_robot, b.plant_params, b.x_home, engine="mujoco",
                             effects=e, initial_efforts=u0)
                  for e in (eff, plant_effects(build(load_scenario(robot="kamal",
                                                                   overrides=ELASTIC)))))
    q0 = np.asarray(held.actuator_tuple())
    for p in (held, free):
        p.set_efforts(u0 + np.array([1.0, 0.0, 0.0]))  # 1 N more on winch 1: below F_c = 2 N
        for _ in range(100):
            p.advance(1e-3)
    assert abs(held.actuator_tuple()[0] - q0[0]) < 0.1 * abs(free.actuator_tuple()[0] - q0[0])


def test_a_closed_brake_locks_its_winch_and_a_released_one_frees_it() -> None:
    """With winch joints a holding brake locks its drum (after the brake's engage time),
    while the elastic cable still carries the platform; released, the drum turns again."""
    from sim_backend.plant import BRAKE_CLOSE_S

    b = build(load_scenario(robot="kamal", overrides=ELASTIC))
    u0 = np.asarray(holding_efforts(b))
    p = make_plant(b.plant_robot, b.plant_params, b.x_home, engine="mujoco",
                   effects=plant_effects(b), initial_efforts=u0)
    p.set_efforts(u0 + np.array([5.0, 0.0, 0.0]))  # winch 1 reels in
    p.command_brakes([True, False, False])
    for _ in range(int(BRAKE_CLOSE_S / 1e-3) + 1):
        p.advance(1e-3)
    assert p.brakes_closed == [True, False, False]
    q_locked = p.actuator_tuple()
    x_locked = p.x
    for _ in range(50):
        p.advance(1e-3)
    assert p.actuator_tuple()[0] == pytest.approx(q_locked[0], abs=1e-4)  # the drum holds
    assert abs(p.actuator_tuple()[2] - q_locked[2]) > 1e-4  # the others turn
    assert max(abs(a - c) for a, c in zip(p.x, x_locked, strict=True)) > 1e-5  # still moving
    p.command_brakes([False, False, False])
    for _ in range(50):
        p.advance(1e-3)
    assert p.actuator_tuple()[0] < q_locked[0] - 1e-3  # released: winch 1 reels in again


@pytest.mark.parametrize("sets,needle", [
    (["plant.cable_ea_n=2e4"], "plant.cable_ea_n without plant.drum_inertia_kgm2"),
])
def test_an_effect_mujoco_does_not_model_is_refused_naming_the_key(
        sets: list[str], needle: str, tmp_path: Path) -> None:
    from paradapt.cli import main

    with pytest.raises(ScenarioError, match=needle):
        build(load_scenario(robot="kamal", overrides=["plant.engine=mujoco", *sets]))
    assert main(["run", "--set", "plant.engine=mujoco", *[a for s in sets for a in ("--set", s)],
                 "--duration", "0.1", "--out", str(tmp_path / "r"), "--quiet",
                 "--no-plots"]) == 2


def test_diamond_refuses_task_space_effects_and_spatial_robots_static_friction() -> None:
    from control.robots import get_robot
    from sim_backend.effects import PlantEffects
    from tests.robots.conftest import SPATIAL8

    dia = get_robot("diamond")
    x0 = np.array([math.pi / 2, math.pi / 3])
    for eff, needle in ((PlantEffects(static_friction=0.01), "plant.static_friction"),
                        (PlantEffects(wrench_step=(0.01, 0.0)), "plant.wrench"),
                        (PlantEffects(payload_kg=0.1), "plant.payload.mass_kg")):
        with pytest.raises(ValueError, match=needle):
            make_plant(dia, dia.true_parameters(), x0, engine="mujoco", effects=eff)
    from paradapt.robotfile import load_robot

    sp = load_robot(SPATIAL8)
    with pytest.raises(ValueError, match="plant.static_friction on a spatial robot"):
        make_plant(sp, sp.true_parameters(), sp.home, engine="mujoco",
                   effects=PlantEffects(static_friction=0.1))


def test_diamond_joint_friction_and_lag_agree_with_the_own_plant() -> None:
    """The ARAS-Diamond with joint Coulomb and viscous friction, the torque lag and its
    quantisation: holding torques plus sinusoids for 0.3 s (open loop it is unstable)."""
    from control.robots import get_robot
    from control.robots.diamond import inverse_dynamics
    from sim_backend.effects import PlantEffects

    robot = get_robot("diamond")
    p = robot.true_parameters()
    x0 = np.array([math.pi / 2, math.pi / 3])
    tau0 = inverse_dynamics(x0, [0.0, 0.0], [0.0, 0.0], params="published")
    eff = PlantEffects(drive_coulomb=0.01, drive_viscous=0.005, torque_bandwidth_hz=100.0,
                       torque_step=0.002)
    plants = [make_plant(robot, p, x0, substep_s=2.5e-4, engine=e, effects=eff,
                         initial_efforts=tau0) for e in ("paradapt", "mujoco")]
    rigid = make_plant(robot, p, x0, substep_s=2.5e-4, engine="mujoco")
    worst = effect = 0.0
    for k in range(300):
        u = tau0 + 0.05 * np.sin(2 * np.pi * np.array([0.7, 1.1]) * k * 1e-3)
        for pl in (*plants, rigid):
            pl.set_efforts(u)
            pl.advance(1e-3)
        worst = max(worst, float(np.max(np.abs(np.subtract(plants[0].x, plants[1].x)))))
        effect = max(effect, float(np.max(np.abs(np.subtract(plants[1].x, rigid.x)))))
    print(f"\ndiamond: {worst * 1e3:.3f} mrad apart, the effects move it {effect * 1e3:.1f} mrad")
    assert abs(plants[0].x[0] - x0[0]) > 0.05  # it moved
    assert effect > 1e-3, effect  # the effects act (milliradians and more) ...
    assert worst <= 1e-3, (worst, effect)  # ... and alike on both plants


@pytest.mark.slow
def test_lab_preset_closed_loop_steady_rms_within_1_5x(tmp_path: Path) -> None:
    """``paradapt run --scenario paradapt/scenarios/kamal_lab.yaml`` on both plants (seed
    0, 20 s): Theorem 1's steady RMS errors agree within 1.5x per axis."""
    out = {}
    for engine in ("paradapt", "mujoco"):
        scn = load_scenario(path=LAB, overrides=[f"plant.engine={engine}"])
        out[engine] = run_built(build(scn), tmp_path / engine)
        assert out[engine]["faults"] == []
    own = np.asarray(out["paradapt"]["steady_rms_error"])
    mjr = np.asarray(out["mujoco"]["steady_rms_error"])
    print(f"\nlab steady RMS: own {own * 1e3} mm, MuJoCo {mjr * 1e3} mm, ratio {mjr / own}")
    assert np.all(own > 0.01), own  # the lab preset's drive train dominates (tens of mm)
    assert np.all(mjr <= 1.5 * own) and np.all(own <= 1.5 * mjr), (own, mjr)


@pytest.mark.slow
def test_diamond_joint_friction_closed_loop_steady_rms_within_1_5x(tmp_path: Path) -> None:
    """The ARAS-Diamond (published set, 5 s) with 0.01 N·m of Coulomb friction per joint:
    the same steady RMS on both plants within 1.5x. (With the 100 Hz lag its loop
    saturates at the edge of stability and the own plant's error depends on its step by
    3x: docs/simulation/mujoco.md gives those figures, no bound is asserted there.)"""
    out = {}
    for engine in ("paradapt", "mujoco"):
        scn = load_scenario(robot="diamond", duration_s=5.0, overrides=[
            f"plant.engine={engine}", "as_built.mode=none", "plant.drive_coulomb=0.01"])
        out[engine] = run_built(build(scn), tmp_path / engine)
        assert out[engine]["faults"] == []
    own = np.asarray(out["paradapt"]["steady_rms_error"])
    mjr = np.asarray(out["mujoco"]["steady_rms_error"])
    print(f"\ndiamond friction steady RMS: own {own} rad, MuJoCo {mjr} rad, ratio {mjr / own}")
    assert np.all(mjr <= 1.5 * own) and np.all(own <= 1.5 * mjr), (own, mjr)


def _described_replay(path: Path, eff: object, seconds: float,
                      amp_n: float = 2.0) -> tuple[float, float, float]:
    """Holding tensions plus sinusoids of ``amp_n`` on a described robot, both plants with ``eff``:
    the largest pose and encoder differences, and the motion."""
    from paradapt.robotfile import load_robot

    r = load_robot(path)
    p, x0 = r.true_parameters(), r.home
    jt = r.jacobian_t(x0, r.actuator_positions(x0, p), p.kin)
    g = r.dyn_regressor(x0, np.zeros(r.n), np.zeros(r.n), np.zeros(r.n)) @ p.dyn
    u0, ok = r.distribute_effort(jt, g, float(r.effort_min.max()), float(r.effort_max.min()),
                                 0.9, 0.1)
    assert ok
    plants = [make_plant(r, p, x0, engine=e, effects=eff, initial_efforts=u0)
              for e in ("paradapt", "mujoco")]
    worst = enc = moved = 0.0
    freq = 0.5 + 0.37 * np.arange(r.m)
    for k in range(int(round(seconds * 1000))):
        u = np.asarray(u0) + amp_n * np.sin(2 * np.pi * freq * k * 1e-3)
        for pl in plants:
            pl.set_efforts(u)
            pl.advance(1e-3)
        worst = max(worst, float(np.max(np.abs(np.subtract(plants[0].x, plants[1].x)))))
        enc = max(enc, float(np.max(np.abs(np.subtract(plants[0].actuator_tuple(),
                                                       plants[1].actuator_tuple())))))
        moved = max(moved, float(np.max(np.abs(np.subtract(plants[0].x, x0)))))
    print(f"\n{path.name}: {worst * 1e3:.4f} mm (mrad) apart, encoders {enc * 1e3:.4f} mm, "
          f"moved {moved * 1e3:.1f} mm")
    return worst, enc, moved


@pytest.mark.slow
def test_spatial_robot_winches_and_elastic_cables_agree() -> None:
    """``spatial8`` (a free-joint platform, gravity along −z) with elastic cables and drums,
    viscous drive friction, the lag, a wrench and a payload: 0.3 s open loop (the own
    plant's numpy 6-DOF step is slow), within 0.1 mm / 0.1 mrad."""
    from sim_backend.effects import PlantEffects
    from tests.robots.conftest import SPATIAL8

    eff = PlantEffects(cable_ea_n=2e4, cable_damping_s=2e-4, cable_extra_length_m=0.3,
                       drum_inertia_kgm2=1e-3, drive_viscous=2.0, torque_bandwidth_hz=100.0,
                       wrench_sinusoid=(0.5, 0.0, 0.0, 0.0, 0.0, 0.05), payload_kg=0.1,
                       payload_t_s=0.1)
    worst, enc, moved = _described_replay(SPATIAL8, eff, 0.3)
    assert moved > 0.01
    assert worst <= SMOOTH_M and enc <= SMOOTH_M, (worst, enc)


@pytest.mark.slow
def test_planar_robot_with_rotation_dry_frictions_agree() -> None:
    """``planar4`` (x, y, θ) with drums, Coulomb drive friction, end-effector friction on
    all three joints, the lag, wrench noise and a payload: 0.5 s open loop (6 N sinusoids:
    the frictions hold it against 2 N) within 1 mm."""
    from sim_backend.effects import PlantEffects
    from tests.robots.conftest import PLANAR4

    eff = PlantEffects(cable_ea_n=2e4, cable_damping_s=2e-4, cable_extra_length_m=0.3,
                       drum_inertia_kgm2=1e-3, drive_coulomb=1.0, static_friction=0.2,
                       torque_bandwidth_hz=100.0, wrench_noise=(0.5, 0.5, 0.01), payload_kg=0.1,
                       payload_t_s=0.1)
    worst, enc, moved = _described_replay(PLANAR4, eff, 0.5, amp_n=6.0)
    assert moved > 0.005
    assert worst <= DRY_M and enc <= DRY_M, (worst, enc)
