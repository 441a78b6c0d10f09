"""Closed loop on the described robots (lockstep simulation, shortened to 12 s; the full
20 s figures are in the docs' cable-robot figures): on the robot as built, with the
estimates starting 5 % of the frame size off on the anchors and 10 % off on the
dynamics, Theorem 1 tracks with steady RMS ≤ 1 mm and ≤ 0.2° per axis at 0.1 mm camera
noise, every tension in its limits, no fault, while the non-adaptive law from the same
start (6 s of it) is ≥ 10× worse on some axis. Also: the refusal of a trajectory that leaves the
wrench-feasible set, and the safe stop when an external wrench makes the pose
infeasible mid-run."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from paradapt.cli import main
from paradapt.experiment import build, run_built
from paradapt.scenario import ScenarioError, load_scenario
from tests.robots.conftest import PLANAR4, SPATIAL8

DATA = Path(__file__).parent / "data"
SHORT = 12.0
#: the non-adaptive law's run in the pair, s
NOMINAL_S = 6.0


def wrong_start(robot: str) -> list[str]:
    """Overrides that start the estimates 5 % of the frame off on every anchor coordinate
    and 10 % off on the dynamics (signs drawn with seed 0), as a lab whose drawing is that
    far from the frame would: what the comparison with the non-adaptive law needs (from
    the nominal start, the robot as built is only millimetres off its description, and
    the nominal law is nearly as good)."""
    from paradapt.robotfile import load_robot

    r = load_robot(robot)
    nk = len(r.kin_names)
    signs = np.random.default_rng(0).choice([-1.0, 1.0], size=nk + len(r.dyn_names))
    init = {name: float(0.05 * s) for name, s in zip(r.kin_names, signs[:nk], strict=True)}
    for j, name in enumerate(r.dyn_names):
        init[name] = 0.10 if name == "m" else float(0.10 * signs[nk + j])
    return [f"initial_error.{k}={v!r}" for k, v in init.items()]


def _run(robot: str, tmp: Path, controller: str = "theorem1", *sets: str) -> dict:
    scn = load_scenario(robot=robot, overrides=[f"duration_s={SHORT}", *wrong_start(robot), *sets],
                        controller=controller)
    return run_built(build(scn), tmp / controller)


def _limits(robot: str) -> np.ndarray:
    """Per task axis: 1 mm on positions, 0.2° on orientations (SI)."""
    from paradapt.robotfile import load_robot

    r = load_robot(robot)
    return np.array([1e-3] * r.d + [math.radians(0.2)] * (r.n - r.d))


def _check_pair(robot: str, tmp: Path) -> None:
    ada = _run(robot, tmp, "theorem1")
    assert ada["faults"] == []
    steady = np.asarray(ada["steady_rms_error"])
    assert np.all(steady <= _limits(robot)), steady
    scn = load_scenario(robot=robot)
    lo, hi = scn.effort["limit_lo"], scn.effort["limit_hi"]
    assert min(ada["tension_min_n"]) >= lo - 1e-9 and max(ada["tension_max_n"]) <= hi + 1e-9
    assert ada["saturations"] == 0
    # the kinematic estimates moved from their (wrong) start
    init, est = ada["initial_estimates"], ada["estimates"]
    assert any(abs(est[k] - init[k]) > 1e-3 for k in init)
    nom = _run(robot, tmp, "nominal", f"duration_s={NOMINAL_S}")
    # the nominal law may end in a safe stop (it cannot hold the orientation): compare
    # its RMS over what it ran with the adaptive law's steady RMS (it does not adapt, so
    # its error from the wrong start is the same in the first 6 s as over 12 s)
    ratio = np.asarray(nom["rms_error"]) / steady
    assert np.max(ratio) >= 10.0, ratio


@pytest.mark.slow
def test_planar4_adaptive_tracks_and_nominal_is_ten_times_worse(tmp_path: Path) -> None:
    _check_pair(str(PLANAR4), tmp_path)


@pytest.mark.slow
def test_spatial8_adaptive_tracks_and_nominal_is_ten_times_worse(tmp_path: Path) -> None:
    _check_pair(str(SPATIAL8), tmp_path)


def test_imported_caspr_model_runs_the_same_way(tmp_path: Path) -> None:
    """`paradapt import-caspr` writes the description the importer gives (under a header
    naming its source),
    and that file runs like the examples: the scenario derived and checked, a short
    closed loop with no fault. (The 12 s accuracy pair runs on three imported CASPR
    models in tests/robots/test_caspr_models.py; box8's figures are in the docs.)"""
    from paradapt.caspr import import_caspr
    from paradapt.robotfile import dump_description

    out = tmp_path / "box8.yaml"
    assert main(["import-caspr", str(DATA / "box8_bodies.xml"), str(DATA / "box8_cables.xml"),
                 "--out", str(out)]) == 0
    want = dump_description(import_caspr(DATA / "box8_bodies.xml", DATA / "box8_cables.xml"))
    text = out.read_text(encoding="utf-8")
    assert text.startswith("# Imported") and yaml.safe_load(text) == yaml.safe_load(want)
    scn = load_scenario(robot=str(out), overrides=["duration_s=1", *wrong_start(str(out))])
    s = run_built(build(scn), tmp_path / "run")
    assert s["faults"] == [] and s["saturations"] == 0
    assert len(s["steady_rms_error"]) == 6 and np.all(np.isfinite(s["steady_rms_error"]))


def test_trajectory_leaving_the_feasible_set_is_refused_naming_time_and_pose() -> None:
    with pytest.raises(ScenarioError, match=r"leaves the wrench-feasible set at t=\d+\.\d{3} s "
                       r"\(X_d=\[.*\]\) under the "
                       r"(nominal model|initial estimates|uncertainty-box corner \d+)"):
        build(load_scenario(robot=str(PLANAR4), overrides=[
            "duration_s=5", "trajectory.amplitude=[0.0, 0.55, 0.0]",
            "trajectory.omega=[1.0, 1.0, 1.0]"]))


def test_the_pre_run_check_uses_each_cables_own_rating(tmp_path: Path) -> None:
    """planar4 with cable c1 rated 10 N (the others 100 N): holding the platform needs
    c1 above 10 N, so the run is refused before it starts. Checked against the largest
    rating for every cable (as before), the trajectory passed and the law clipped c1."""
    text = PLANAR4.read_text(encoding="utf-8")
    old = "name: c1, anchor: [-1.0, 1.0], attachment: [-0.1, 0.05], tension_min_n: 2.0, " \
          "tension_max_n: 100.0"
    assert old in text
    weak = tmp_path / "planar4_weak_c1.yaml"
    weak.write_text(text.replace(old, old.replace("100.0", "10.0")), encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"leaves the wrench-feasible set at t=0\.000 s .*"
                       r"each cable's rating up to 100\.0 N"):
        build(load_scenario(robot=str(weak), overrides=["duration_s=5"]))
    build(load_scenario(robot=str(PLANAR4), overrides=["duration_s=5"]))  # rated 100 N: runs


def test_cli_refuses_before_running(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    status = main(["run", "--robot", str(PLANAR4), "--duration", "5", "--quiet", "--no-plots",
                   "--out", str(tmp_path / "r"), "--set", "trajectory.amplitude=[0.0, 0.55, 0.0]",
                   "--set", "trajectory.omega=[1.0, 1.0, 1.0]"])
    assert status == 2
    assert "leaves the wrench-feasible set at t=" in capsys.readouterr().err
    assert not (tmp_path / "r" / "log.csv").exists()


def test_external_wrench_beyond_the_cables_ends_in_a_safe_stop(tmp_path: Path) -> None:
    """150 N down on a 1 kg platform whose cables can pull ~140 N up: the commanded
    wrench becomes infeasible and stays so; the supervisor stops the run, saying why,
    with the drives ramped to the holding tension and disabled."""
    s = _run(str(PLANAR4), tmp_path, "theorem1", "duration_s=2",
             "disturbance={t_s: 1.0, wrench: [0.0, -150.0, 0.0]}", "safety.max_error_m=0.5")
    assert len(s["faults"]) == 1
    assert "sustained infeasibility" in s["faults"][0] and "(limit 50)" in s["faults"][0]
    t_fault = float(s["faults"][0].split("t=")[1].split(" s")[0])
    assert 1.05 <= t_fault < 1.5
    from hal.runlog import read_log

    log = read_log(tmp_path / "theorem1" / "log.csv")
    assert np.all(log["feasible"][log["t_s"] < 1.0] == 1)
    # the 50 logged infeasible cycles before the 51st (the fault) and the 2 stop-ramp rows
    assert np.all(log["feasible"][-52:-2] == 0)


@pytest.mark.parametrize("value,match", [
    ("{t_s: 1.0}", r"disturbance=.* must be \{t_s: s, wrench: \[3 values\]\}"),
    ("{t_s: 99.0, wrench: [0, 0, 0]}", r"disturbance.t_s=99.0 out of range: allowed \[0, 2\] s"),
    ("{t_s: 1.0, wrench: [0, 0]}", r"disturbance.wrench=\[0, 0\] must be 3 finite numbers"),
])
def test_bad_disturbance_refused(value: str, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        build(load_scenario(robot=str(PLANAR4), overrides=["duration_s=2",
                                                           f"disturbance={value}"]))
