"""The safe stop of a robot whose weight hangs on its cables: the statics of the last
pose held, the holding brakes closed, and the simulated platform held where the stop
began (``summary.json`` → ``stop.platform_drop_m`` ≤ 5 mm, the plant run on for 2 s), for
every kind of injected fault on CAROCA and CoGiRo (the CASPR models, imported); taut
cables by default and a slack cable faulted; the described robot's virtual rig on every
simulated backend; the backend's refusals before the scenario is derived."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hal.backends.common import FAULT_KINDS
from paradapt.cli import EXIT_FAULT, main
from paradapt.experiment import build, run_built
from paradapt.robotfile import load_robot
from paradapt.scenario import load_scenario

DATA = Path(__file__).parent / "data"
SPATIAL8 = Path(__file__).resolve().parents[2] / "paradapt" / "robots" / "spatial8.yaml"
#: the largest drop of the platform after a stop the tests allow, m
DROP_LIMIT_M = 5e-3
#: the fault kinds of the CAN-based backends (garbage-bytes is a serial byte stream)
CAN_KINDS = sorted(k for k, where in FAULT_KINDS.items() if "can" in where)


@pytest.fixture(scope="module")
def caspr(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """CAROCA, CoGiRo and IPAnema 2 imported from their CASPR files, and the shipped
    spatial example."""
    out = tmp_path_factory.mktemp("caspr")
    paths = {"spatial8": SPATIAL8}
    for name in ("caroca", "cogiro", "ipanema2"):
        path = out / f"{name}.yaml"
        assert main(["import-caspr", str(DATA / f"{name}_bodies.xml"),
                     str(DATA / f"{name}_cables.xml"), "--out", str(path)]) == 0
        paths[name] = path
    return paths


@pytest.fixture(scope="module")
def scenarios(caspr: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Their derived scenarios, written once (deriving one takes seconds)."""
    import yaml

    from paradapt.robotfile import default_scenario

    out = {}
    for name, path in caspr.items():
        f = tmp_path_factory.mktemp("scenarios") / f"{name}-scenario.yaml"
        f.write_text(yaml.safe_dump(default_scenario(path), sort_keys=False))
        out[name] = f
    return out


def _stop_run(scenario: Path, tmp: Path, backend: str, kind: str | None,
              *sets: str) -> dict[str, Any]:
    """A short lockstep run with ``kind`` injected at 0.2 s (or ``sets`` faulting it)."""
    from paradapt.backends import open_for_scenario

    scn = load_scenario(path=scenario, overrides=["duration_s=0.6", *sets], backend=backend)
    b = build(scn)
    if backend == "sim":
        return run_built(b, tmp / "run")
    opts: dict[str, Any] = {"interface": "virtual", "lockstep": True}
    if kind is not None:
        opts["inject"] = [f"{kind}@0.2"]
    rig, clock = open_for_scenario(b, scn, opts)
    return run_built(b, tmp / "run", rig=rig, clock=clock)


def _assert_held(s: dict[str, Any]) -> None:
    assert s["faults"], "the run was to end in a safe stop"
    stop = s["stop"]
    assert stop["brakes"] is True
    assert stop["brakes_closed"] and all(stop["brakes_closed"]), stop
    assert stop["observed_s"] > 0.0
    assert 0.0 <= stop["platform_drop_m"] <= DROP_LIMIT_M, stop


# ---------------------------------------------------------------------- the plant
def _caroca_at_statics(caspr: dict) -> tuple[Any, Any, np.ndarray, np.ndarray]:
    """CAROCA (150 kg) at home with its true parameters, and the tensions (≥ 20 N) that
    hold it there at rest."""
    from control.distribution import distribute_wrench

    robot = load_robot(caspr["caroca"])
    true = robot.true_parameters()
    x0 = np.asarray(robot.home, dtype=float)
    z = np.zeros(robot.n)
    weight = robot.dyn_regressor(x0, z, z, z) @ true.dyn
    u, ok = distribute_wrench(robot.wrench_matrix(x0, true), weight,
                              np.full(robot.m, 20.0), robot.effort_max, 0.1)
    assert ok
    return robot, true, x0, u


def test_locked_drums_hold_the_platform_and_free_ones_let_it_fall(caspr: dict) -> None:
    from sim_backend.plant import BRAKE_CLOSE_S, Plant

    robot, true, x0, u = _caroca_at_statics(caspr)
    drops = {}
    for case in ("held", "braked at 0 N", "free at 0 N"):
        plant = Plant(robot, true, x0, substep_s=1e-3)
        plant.set_efforts(u if case == "held" else np.zeros(robot.m))
        if case != "free at 0 N":
            plant.command_brakes([True] * robot.m)
        low = 0.0
        for _ in range(300):
            plant.advance(1e-3)
            low = min(low, plant.x[2] - x0[2])
        drops[case] = -low
        closed = plant.brakes_closed
        assert all(closed) if case != "free at 0 N" else not any(closed)
    assert drops["held"] < 1e-9  # statics held while the brakes closed, then locked
    # the brakes take BRAKE_CLOSE_S to hold: a platform at 0 N falls freely until then
    free_fall = 0.5 * 9.81 * BRAKE_CLOSE_S ** 2
    assert 0.5 * free_fall < drops["braked at 0 N"] < 1.2 * free_fall
    assert drops["free at 0 N"] > 0.3  # 300 ms of free fall: 0.44 m


@pytest.mark.parametrize("effects", [
    {"drive_coulomb": 2.0, "drive_viscous": 5.0, "torque_bandwidth_hz": 200.0},
    {"cable_ea_n": 2.0e5, "cable_damping_s": 0.01, "drum_inertia_kgm2": 1e-3,
     "drive_coulomb": 2.0}], ids=["friction-lag", "elastic-winches"])
def test_brakes_hold_the_platform_on_the_plant_with_drive_trains(caspr: dict,
                                                                 effects: dict) -> None:
    """The plant with drive-train effects honours the holding brakes as the rigid one
    does: drives at 0 N and brakes commanded, the platform falls only until the brakes
    hold (≈ g·BRAKE_CLOSE_S²/2), then stays; without the brakes it falls freely."""
    from sim_backend.effects import PlantEffects, make_plant
    from sim_backend.plant import BRAKE_CLOSE_S

    robot, true, x0, u = _caroca_at_statics(caspr)
    drops, ends = {}, {}
    for braked in (True, False):
        plant = make_plant(robot, true, x0, 1e-3, PlantEffects(**effects), initial_efforts=u)
        assert type(plant).__name__ == "EffectsPlant"
        plant.set_efforts(np.zeros(robot.m))
        if braked:
            plant.command_brakes([True] * robot.m)
        low = 0.0
        for k in range(300):
            plant.advance(1e-3)
            low = min(low, plant.x[2] - x0[2])
            if k == 99:
                at_100ms = (plant.x, plant.actuator_tuple())
        drops[braked] = -low
        ends[braked] = (at_100ms, (plant.x, plant.actuator_tuple()))
        assert all(plant.brakes_closed) is braked
    free_fall = 0.5 * 9.81 * BRAKE_CLOSE_S ** 2
    assert drops[True] < 1.5 * free_fall, drops
    # held: the pose and the encoders do not change once the brakes hold
    (x1, q1), (x2, q2) = ends[True]
    assert np.max(np.abs(np.subtract(x2, x1))) < 1e-9 and np.max(np.abs(np.subtract(q2, q1))) < 1e-12
    assert drops[False] > 0.2, drops  # 300 ms without brakes or tension


def test_holding_tensions_carry_the_weight_within_the_limits(caspr: dict) -> None:
    robot = load_robot(caspr["cogiro"])
    nom = robot.nominal_parameters()
    x = np.asarray(robot.home, dtype=float) + np.array([0.1, -0.05, 0.2, 0.02, 0.0, -0.03])
    lo, hi = np.full(robot.m, 100.0), np.full(robot.m, 5000.0)
    u, ok = robot.holding_tensions(x, nom, lo, hi, 0.1)
    z = np.zeros(robot.n)
    assert ok and np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9)
    assert np.allclose(robot.wrench_matrix(x, nom) @ u, robot.dyn_regressor(x, z, z, z) @ nom.dyn,
                       atol=1e-6)
    assert robot.hangs_on_cables


# ------------------------------------------------------------------- the defaults
def test_described_defaults_keep_cables_taut_and_brake(scenarios: dict) -> None:
    """CAROCA's cables are described with tension_min_n 0: the derived scenario's u_min
    is 2 % of the rating (20 N), the slack threshold 1 % (10 N), the hold the statics
    and the stop closes the brakes; CoGiRo keeps its own 100 N."""
    import yaml

    caroca = yaml.safe_load(scenarios["caroca"].read_text())
    assert caroca["effort"]["u_min"] == pytest.approx(20.0)
    assert caroca["effort"]["limit_lo"] == pytest.approx(20.0)
    assert caroca["safety"]["slack_n"] == pytest.approx(10.0)
    assert caroca["safety"]["hold"] == "statics" and caroca["safety"]["brakes"] is True
    cogiro = yaml.safe_load(scenarios["cogiro"].read_text())
    assert cogiro["effort"]["u_min"] == pytest.approx(100.0)
    assert cogiro["safety"]["slack_n"] == pytest.approx(50.0)


def test_the_kamal_ol_molk_stop_is_unchanged(tmp_path: Path) -> None:
    """The hand-written robot keeps its 2 N hold and no brakes; its plant is not run on."""
    from paradapt.backends import open_for_scenario

    scn = load_scenario(robot="kamal", overrides=["duration_s=0.4"], backend="can")
    b = build(scn)
    rig, clock = open_for_scenario(b, scn, {"interface": "virtual", "lockstep": True,
                                            "inject": ["drive-fault@0.2"]})
    s = run_built(b, tmp_path / "k", rig=rig, clock=clock)
    assert "drive 1 is no longer ENABLED" in s["faults"][0]
    assert s["stop"] == {"hold_n": [2.0, 2.0, 2.0], "brakes": False, "brakes_closed": None,
                         "platform_drop_m": None, "observed_s": 0.0}


# ------------------------------------------------------------------ the stops
def test_sim_backend_stop_holds_cogiro(scenarios: dict, tmp_path: Path) -> None:
    """A tracking-error stop on the in-process sim backend."""
    s = _stop_run(scenarios["cogiro"], tmp_path, "sim", None, "safety.max_error_m=0.0001")
    _assert_held(s)
    assert "tracking error" in s["faults"][0]
    hold = np.asarray(s["stop"]["hold_n"])
    assert hold.sum() > 893.0  # the statics carry the 91 kg platform


@pytest.mark.parametrize(("robot", "kind"), [("caroca", "drive-fault"), ("cogiro", "drive-fault"),
                                             ("cogiro", "estop")])
def test_can_stop_holds_the_platform(scenarios: dict, tmp_path: Path, robot: str, kind: str) -> None:
    s = _stop_run(scenarios[robot], tmp_path, "can", kind)
    _assert_held(s)


@pytest.mark.parametrize("robot", ["ipanema2", "spatial8"])
@pytest.mark.parametrize("kind", ["drive-fault", "bus-off", "kill-firmware"])
def test_ipanema_and_the_spatial_example_stop_holding_the_platform(
        scenarios: dict, tmp_path: Path, robot: str, kind: str) -> None:
    """The other robots whose weight hangs on cables: the faults that take the drives'
    torque off or leave the host blind (every kind runs on CAROCA and CoGiRo below)."""
    _assert_held(_stop_run(scenarios[robot], tmp_path, "can", kind))


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["caroca", "cogiro"])
@pytest.mark.parametrize("kind", CAN_KINDS)
def test_every_fault_kind_on_can_ends_with_the_platform_held(scenarios: dict, tmp_path: Path,
                                                              robot: str, kind: str) -> None:
    _assert_held(_stop_run(scenarios[robot], tmp_path, "can", kind))


@pytest.mark.parametrize("robot", ["cogiro"])
def test_cia402_stop_holds_the_platform(scenarios: dict, tmp_path: Path, robot: str) -> None:
    pytest.importorskip("canopen")
    s = _stop_run(scenarios[robot], tmp_path, "cia402", "drive-fault")
    _assert_held(s)
    assert "EMCY 0x2310" in s["faults"][0]


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["caroca", "cogiro"])
@pytest.mark.parametrize("kind", CAN_KINDS)
def test_every_fault_kind_on_cia402_ends_with_the_platform_held(scenarios: dict, tmp_path: Path,
                                                                 robot: str, kind: str) -> None:
    pytest.importorskip("canopen")
    _assert_held(_stop_run(scenarios[robot], tmp_path, "cia402", kind))


def test_without_brakes_the_platform_falls(scenarios: dict, tmp_path: Path) -> None:
    """The same drive fault with the brakes off and a 100 N hold (the stop before
    brakes): the platform falls (the run-on ends once it fell 1 m)."""
    s = _stop_run(scenarios["cogiro"], tmp_path, "can", "drive-fault", "safety.brakes=false",
                  "safety.hold=100")
    assert s["stop"]["brakes"] is False
    assert s["stop"]["platform_drop_m"] > 0.5


# ------------------------------------------------------------------ slack
def test_a_slack_cable_is_a_fault(scenarios: dict, tmp_path: Path) -> None:
    """The drives report a tension below safety.slack_n on cable 3 from 0.1 s on: the
    loop stops, naming the cable, and still holds the platform."""
    from paradapt.backends import open_for_scenario

    scn = load_scenario(path=scenarios["caroca"], overrides=["duration_s=0.4"],
                        backend="can")
    b = build(scn)
    rig, clock = open_for_scenario(b, scn, {"interface": "virtual", "lockstep": True})
    real = rig.drives.measured_effort  # type: ignore[attr-defined]
    calls = {"n": 0}

    def measured() -> list[float]:
        calls["n"] += 1
        u = list(real())
        if calls["n"] > 100:
            u[2] = 3.0
        return u

    rig.drives.measured_effort = measured  # type: ignore[attr-defined]
    s = run_built(b, tmp_path / "slack", rig=rig, clock=clock)
    assert len(s["faults"]) == 1
    assert "slack cable 3: tension 3 N below the slack threshold 10 N" in s["faults"][0]
    _assert_held(s)


def test_slack_threshold_above_the_lower_limit_is_refused(scenarios: dict) -> None:
    from paradapt.scenario import ScenarioError

    with pytest.raises(ScenarioError, match=r"safety.slack_n=30 N is above effort.limit_lo=20 N"):
        build(load_scenario(path=scenarios["caroca"],
                            overrides=["duration_s=0.3", "safety.slack_n=30"]))


# ------------------------------------------------------------------ refusals
def test_refusals_come_before_the_scenario_is_derived(caspr: dict, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch,
                                                      capsys: pytest.CaptureFixture) -> None:
    """A hardware file of 3 drives for the 8-cable CoGiRo, and --inject without simulated
    drives, are refused without deriving the scenario (which takes seconds)."""
    import paradapt.robotfile as rf

    def derived(*_a: object, **_k: object) -> None:
        raise AssertionError("the scenario was derived before the refusal")

    monkeypatch.setattr(rf, "default_scenario", derived)
    lab = Path(__file__).resolve().parents[2] / "deploy" / "kamal-lab.yaml"
    base = ["run", "--robot", str(caspr["cogiro"]), "--quiet", "--no-plots",
            "--out", str(tmp_path / "r")]
    assert main([*base, "--backend", "can", "--config", str(lab), "--interface", "virtual",
                 "--lockstep"]) == 2
    assert "robot.drives has 3 entries; cogiro has 8 actuators" in capsys.readouterr().err
    assert main([*base, "--backend", "can", "--inject", "drive-fault@0.2"]) == 2
    assert "--inject needs the simulated firmware (--interface virtual)" in (
        capsys.readouterr().err)
    assert main([*base, "--backend", "serial", "--port", "sim", "--lockstep"]) == 2
    assert "lockstep is not available on the serial backend" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_an_injected_drive_fault_on_a_described_robot_ends_held_from_the_cli(caspr: dict,
                                                                            tmp_path: Path) -> None:
    """`paradapt run --robot CoGiRo.yaml --backend can --interface virtual --lockstep
    --inject drive-fault@…` runs on the robot's own 8 drives and stops holding it."""
    out = tmp_path / "cli"
    status = main(["run", "--robot", str(caspr["cogiro"]), "--backend", "can", "--interface",
                   "virtual", "--lockstep", "--inject", "drive-fault@0.2", "--duration", "0.6",
                   "--quiet", "--no-plots", "--no-mcap", "--out", str(out)])
    assert status == EXIT_FAULT  # a fault: the safe stop
    s = json.loads((out / "summary.json").read_text())
    assert "drive 1 is no longer ENABLED" in s["faults"][0]
    assert len(s["tension_max_n"]) == 8
    _assert_held(s)
