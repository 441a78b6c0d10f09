"""The MuJoCo plant (``plant.engine: mujoco``) against the project's own plant.

Open loop: the same tension (torque) sequence applied to both plants for 2 s gives the
same motion — positions within 0.1 mm, orientations within 0.1 mrad, cable lengths within
0.1 mm — for the Kamal-ol-molk (the tensions of a closed-loop run), a planar robot with
rotation and a spatial one with its centre of mass off the reference point, products of
inertia and a tilted home orientation (tensions that hold it plus sinusoids: the platform
moves by decimetres and turns by radians), and the ARAS-Diamond (its loop closed by
MuJoCo's equality constraint). Closed loop: the default runs' steady RMS errors within
1.5x. Every simulated backend runs on either plant. Skipped only without the ``mujoco``
package (the test extra installs it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from control.robots.described import DescribedCableRobot, expm_so3
from hal.runlog import read_log
from paradapt.experiment import build, run_built
from paradapt.robotfile import parse_description
from paradapt.scenario import load_scenario
from sim_backend.engines import ENGINES, make_plant
from tests.robots.conftest import PLANAR4, SPATIAL8

mujoco = pytest.importorskip("mujoco", reason="plant.engine: mujoco needs the mujoco package")

from sim_backend.mujoco_diamond import MujocoDiamondPlant  # noqa: E402
from sim_backend.mujoco_plant import MujocoPlant  # noqa: E402

PERIOD_S = 1e-3
POS_TOL_M = 1e-4
ROT_TOL_RAD = 1e-4


def _asymmetric(kind: str) -> DescribedCableRobot:
    """The shipped examples with the centre of mass off p, a full inertia with products
    (physical: MuJoCo checks the triangle inequality) and, spatial, a tilted home."""
    if kind == "xyz":
        text = SPATIAL8.read_text()
        text = text.replace("com_m: [0.0, 0.0, 0.0]", "com_m: [0.03, -0.02, 0.05]")
        text = text.replace("inertia_kgm2: [0.03, 0.03, 0.03, 0.0, 0.0, 0.0]",
                            "inertia_kgm2: [0.04, 0.035, 0.03, 0.004, -0.003, 0.002]")
        text = text.replace("home_orientation_rad: [0.0, 0.0, 0.0]",
                            "home_orientation_rad: [0.2, -0.1, 0.3]")
    else:
        text = PLANAR4.read_text().replace("com_m: [0.0, 0.0]", "com_m: [0.03, -0.02]")
    return DescribedCableRobot(parse_description(text))


def _holding_plus_sines(robot: DescribedCableRobot, seconds: float, amp_n: float) -> np.ndarray:
    """Tensions that hold the platform at home, plus a sinusoid per cable (0.5–3 Hz)."""
    p, x0 = robot.true_parameters(), robot.home
    jt = robot.jacobian_t(x0, robot.actuator_positions(x0, p), p.kin)
    g = robot.dyn_regressor(x0, np.zeros(robot.n), np.zeros(robot.n), np.zeros(robot.n)) @ p.dyn
    u0, ok = robot.distribute_effort(jt, g, float(robot.effort_min.max()),
                                     float(robot.effort_max.min()), 0.9, 0.1)
    assert ok
    t = np.arange(int(round(seconds / PERIOD_S)))[:, None] * PERIOD_S
    freq = 0.5 + 0.37 * np.arange(robot.m)[None, :]
    return np.asarray(u0)[None, :] + amp_n * np.sin(2 * np.pi * freq * t)


def _replay(robot, x0, efforts: np.ndarray, substep_s: float = 5e-4) -> dict[str, float]:  # noqa: ANN001
    """Both plants driven by the same efforts: the largest differences and the motion."""
    p = robot.true_parameters()
    own = make_plant(robot, p, x0, substep_s=substep_s, engine="paradapt")
    mjp = make_plant(robot, p, x0, substep_s=substep_s, engine="mujoco")
    d = 3 if getattr(robot, "kind", "") == "xyz" else 2
    xyz = getattr(robot, "kind", "") == "xyz"
    out = {"pos": 0.0, "rot": 0.0, "q": 0.0, "moved": 0.0, "turned": 0.0}
    r0 = getattr(robot, "_r0", None)
    for u in efforts:
        own.set_efforts(u)
        mjp.set_efforts(u)
        own.advance(PERIOD_S)
        mjp.advance(PERIOD_S)
        xa, xb = np.asarray(own.x), np.asarray(mjp.x)
        out["pos"] = max(out["pos"], float(np.max(np.abs(xa[:d] - xb[:d]))))
        out["moved"] = max(out["moved"], float(np.max(np.abs(xa[:d] - np.asarray(x0)[:d]))))
        if xyz:  # the angle between the two orientations (φ itself may wrap at π)
            ra, rb = expm_so3(xa[3:]) @ r0, expm_so3(xb[3:]) @ r0
            c = (np.trace(ra.T @ rb) - 1.0) / 2.0
            out["rot"] = max(out["rot"], math.acos(min(1.0, max(-1.0, c))))
            out["turned"] = max(out["turned"], float(np.linalg.norm(xa[3:] - np.asarray(x0)[3:])))
        elif len(xa) > d:
            out["rot"] = max(out["rot"], float(np.max(np.abs(xa[d:] - xb[d:]))))
            out["turned"] = max(out["turned"], float(np.max(np.abs(xa[d:] - np.asarray(x0)[d:]))))
        out["q"] = max(out["q"], float(np.max(np.abs(np.subtract(own.actuator_tuple(),
                                                                 mjp.actuator_tuple())))))
    return out


def test_kamal_open_loop_agrees_with_the_own_plant(tmp_path: Path) -> None:
    """The tensions of a 2 s closed-loop run (start-up, ramp, figure eight), replayed."""
    scn = load_scenario(robot="kamal", duration_s=2.0)
    b = build(scn)
    run_built(b, tmp_path)
    log = read_log(tmp_path / "log.csv")
    efforts = np.column_stack([log[f"u{i}_n"] for i in (1, 2, 3)])
    assert len(efforts) == 2000
    res = _replay(b.robot, b.x_home, efforts, scn.plant_substep_s)
    assert res["moved"] > 0.01, res  # the replay moves the robot by centimetres
    assert res["pos"] <= POS_TOL_M and res["q"] <= POS_TOL_M, res


def test_kamal_gravity_is_minus_y_and_tendons_are_the_actuator_lengths() -> None:
    """With no tension the point mass falls at g along −y; the tendon lengths are the
    hand-written model's q = (l1 + 2 l3, l1 + 2 l7, 2 l5)."""
    from control.robots import get_robot
    from control.robots.kamal import G0

    robot = get_robot("kamal")
    x0 = np.array([0.7, 1.1])
    plant = MujocoPlant(robot, robot.true_parameters(), x0, substep_s=5e-4)
    assert plant.actuator_tuple() == pytest.approx(
        tuple(robot.actuator_positions(x0, robot.true_parameters())), abs=1e-12)
    plant.set_efforts([0.0, 0.0, 0.0])
    plant.advance(0.1)
    assert plant.x[0] == pytest.approx(0.7, abs=1e-12)
    assert plant.x[1] == pytest.approx(1.1 - 0.5 * G0 * 0.1 ** 2, abs=1e-9)
    assert plant.xdot[1] == pytest.approx(-G0 * 0.1, abs=1e-9)


@pytest.mark.parametrize("kind", ["xyth", pytest.param("xyz", marks=pytest.mark.slow)])
def test_described_robot_open_loop_agrees_for_two_seconds(kind: str) -> None:
    robot = _asymmetric(kind)
    res = _replay(robot, robot.home, _holding_plus_sines(robot, 2.0, 0.5))
    assert res["moved"] > 0.005 and res["turned"] > 0.01, res
    assert res["pos"] <= POS_TOL_M and res["q"] <= POS_TOL_M, res
    assert res["rot"] <= ROT_TOL_RAD, res


def test_spatial_robot_open_loop_agrees_half_a_second() -> None:
    """The spatial check's quick version (the 2 s one is marked slow: the own plant's
    numpy 6-DOF step is slow): the platform turns by radians, both plants agree."""
    robot = _asymmetric("xyz")
    res = _replay(robot, robot.home, _holding_plus_sines(robot, 0.5, 0.5))
    assert res["moved"] > 0.005 and res["turned"] > 0.1, res
    assert res["pos"] <= POS_TOL_M and res["q"] <= POS_TOL_M and res["rot"] <= ROT_TOL_RAD, res


def test_unphysical_inertia_is_refused_with_the_reason() -> None:
    from tests.robots.conftest import asymmetric

    robot = asymmetric("xyz")  # principal moments that violate A + B >= C
    with pytest.raises(ValueError, match="A \\+ B < C"):
        make_plant(robot, robot.true_parameters(), robot.home, engine="mujoco")


def test_diamond_open_loop_agrees_and_the_loop_stays_closed() -> None:
    """Holding torques plus sinusoids from the paper's start pose (the robot falls away
    from it by ~0.2 rad in 0.3 s: open loop it is unstable, so 0.3 s, not 2 s)."""
    from control.robots import get_robot
    from control.robots.diamond import inverse_dynamics

    robot = get_robot("diamond")
    p = robot.true_parameters()
    x0 = np.array([math.pi / 2, math.pi / 3])
    tau0 = inverse_dynamics(x0, [0.0, 0.0], [0.0, 0.0], params="published")
    own = make_plant(robot, p, x0, substep_s=2.5e-4)
    mjp = make_plant(robot, p, x0, substep_s=2.5e-4, engine="mujoco")
    assert isinstance(mjp, MujocoDiamondPlant)
    worst = closure = 0.0
    for k in range(300):
        u = tau0 + 0.05 * np.sin(2 * np.pi * np.array([0.7, 1.1]) * k * PERIOD_S)
        own.set_efforts(u)
        mjp.set_efforts(u)
        own.advance(PERIOD_S)
        mjp.advance(PERIOD_S)
        worst = max(worst, float(np.max(np.abs(np.subtract(own.x, mjp.x)))))
        closure = max(closure, mjp.closure_error_m())
    assert abs(own.x[0] - x0[0]) > 0.1  # it moved
    assert worst <= 1e-6, worst
    assert closure <= 1e-8, closure
    assert mjp.actuator_tuple() == pytest.approx(own.actuator_tuple(), abs=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["kamal", "diamond"])
def test_default_closed_loop_steady_rms_within_1_5x(tmp_path: Path, robot: str) -> None:
    """The default scenario (same seed) on both plants: the steady RMS errors agree. The
    ARAS-Diamond on its published set: its as-built draw moves each of its lumped
    dynamic parameters on its own, which need not be a rigid body MuJoCo can build."""
    out = {}
    extra = ["as_built.mode=none"] if robot == "diamond" else []
    for engine in ENGINES:
        scn = load_scenario(robot=robot, overrides=[f"plant.engine={engine}", *extra])
        out[engine] = run_built(build(scn), tmp_path / engine)
        assert out[engine]["faults"] == []
    own = np.asarray(out["paradapt"]["steady_rms_error"])
    mjr = np.asarray(out["mujoco"]["steady_rms_error"])
    assert np.all(mjr <= 1.5 * own) and np.all(own <= 1.5 * mjr), (own, mjr)
    assert json.loads((tmp_path / "mujoco" / "summary.json").read_text())["faults"] == []


def _plant_of(rig) -> object:  # noqa: ANN001
    world = rig.info.get("world")
    if world is not None:
        return world.plant
    return rig.info["plant"].plant  # the firmware's RecordingPlant


@pytest.mark.parametrize("backend", ["sim", "can", "cia402"])
def test_every_simulated_backend_runs_on_either_plant(tmp_path: Path, backend: str) -> None:
    from paradapt.backends import open_for_scenario

    res = {}
    for engine in ENGINES:
        b = build(load_scenario(duration_s=1.0, backend=backend,
                                overrides=[f"plant.engine={engine}"]))
        opts = {} if backend == "sim" else {"interface": "virtual", "lockstep": True}
        rig, clock = open_for_scenario(b, b.scenario, opts)
        plant = _plant_of(rig)
        assert isinstance(plant, MujocoPlant) == (engine == "mujoco"), type(plant)
        res[engine] = run_built(b, tmp_path / engine, rig=rig, clock=clock)
        assert res[engine]["faults"] == []
    # the same run on the two plants: the same tracking (to the plants' agreement)
    a, m = np.asarray(res["paradapt"]["rms_error"]), np.asarray(res["mujoco"]["rms_error"])
    assert np.all(np.abs(a - m) <= 1e-6), (a, m)
    assert np.all(m < 1e-3)


def test_serial_firmware_process_builds_the_mujoco_plant(monkeypatch: pytest.MonkeyPatch) -> None:
    """The serial backend's firmware process builds its plant from the spec its parent
    puts in the environment; the engine travels with it."""
    from sim_backend.firmware.robot_plant import ENV_VAR, plant_from_env, plant_spec_json

    monkeypatch.setenv(ENV_VAR, plant_spec_json("kamal", [1.0, 0.9], 5e-4, "mujoco"))
    assert isinstance(plant_from_env(3).plant, MujocoPlant)
    monkeypatch.setenv(ENV_VAR, plant_spec_json("kamal", [1.0, 0.9], 5e-4))
    assert not isinstance(plant_from_env(3).plant, MujocoPlant)


@pytest.mark.parametrize("kind,wrench", [("xyth", [3.0, -2.0, 0.1]),
                                         ("xyz", [3.0, -2.0, 4.0, 0.0, 0.0, 0.0]),
                                         ("xyz", [0.0, 0.0, 0.0, 0.2, -0.1, 0.15])])
def test_external_wrench_acts_as_on_the_own_plant(kind: str, wrench: list[float]) -> None:
    """``schedule_wrench`` (the disturbance of described robots' scenarios) from 0.1 s on:
    the same motion on both plants (a spatial torque is mapped to the body once a
    period, so it is held over 1 ms: still within the bounds)."""
    robot = _asymmetric(kind)
    p = robot.true_parameters()
    own = make_plant(robot, p, robot.home, engine="paradapt")
    mjp = make_plant(robot, p, robot.home, engine="mujoco")
    free = make_plant(robot, p, robot.home, engine="mujoco")  # no wrench: the contrast
    for plant in (own, mjp):
        plant.schedule_wrench(0.1, wrench)
    efforts = _holding_plus_sines(robot, 0.4, 0.0)
    d = 3 if kind == "xyz" else 2
    effect = 0.0
    for u in efforts:
        for plant in (own, mjp, free):
            plant.set_efforts(u)
            plant.advance(PERIOD_S)
        assert np.max(np.abs(np.subtract(own.x[:d], mjp.x[:d]))) <= POS_TOL_M
        assert np.max(np.abs(np.subtract(own.x[d:], mjp.x[d:]))) <= ROT_TOL_RAD
        effect = max(effect, float(np.max(np.abs(np.subtract(mjp.x, free.x)))))
    assert effect > 1e-3  # the wrench acted: a millimetre or a milliradian and more


def test_an_as_built_diamond_mujoco_cannot_build_is_refused_before_the_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The as-built draw of the Diamond's lumped parameters (seed 0) gives a link no rigid
    body has: the run is refused with exit 2 and the way out, not a traceback; the
    published set runs."""
    from paradapt.cli import main

    args = ["run", "--robot", "diamond", "--set", "plant.engine=mujoco", "--duration", "0.05",
            "--no-plots", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "drawn")]) == 2
    err = capsys.readouterr().err
    assert "plant.engine=mujoco: MuJoCo refuses this ARAS-Diamond" in err
    assert "inertia must have positive eigenvalues" in err and "as_built.mode=none" in err
    assert "Traceback" not in err
    assert main([*args, "--set", "as_built.mode=none", "--out", str(tmp_path / "nominal")]) == 0
