"""paradapt tune and gains files: validation, --gains FILE, the search never worse than its start."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from paradapt.cli import main as cli_main
from paradapt.sweep import SweepSpecError
from paradapt.tune import GainsFileError, load_gains_file, parse_tune_spec, run_tune, write_gains_file

#: the Kamal-ol-molk default preset's theorem1 gains (paradapt/scenarios/kamal.yaml)
GAINS = {"K1": [10.0, 10.0], "K2": [50.0, 50.0], "delta": 100.0, "rho": 1.0, "Gamma": [2.0],
         "gamma_k": [0.2, 0.2]}
SPEC = {
    "base": {"robot": "kamal", "set": {"duration_s": 0.4}},
    "controller": "theorem1",
    "search": {"rho": {"range": [0.3, 3.0], "log": True}, "gamma_k": {"range": [0.05, 1.0]}},
    "scenarios": {"axes": {"initial_error.default_kin": [0.0, 0.1], "seed": [0]}},
    "trials": 3,
    "compare": ["paper"],
}


def _gains_file(tmp_path: Path, **over: object) -> Path:
    data = {"robot": "kamal", "controller": "theorem1", "gains": {**GAINS, **over}}
    p = tmp_path / "g.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_run_with_a_gains_file_equals_the_run_with_the_same_preset(tmp_path: Path) -> None:
    p = write_gains_file(tmp_path / "same.yaml", "kamal", "theorem1", GAINS)
    assert cli_main(["run", "--gains", str(p), "--duration", "0.5", "--quiet", "--no-plots",
                     "--out", str(tmp_path / "a")]) == 0
    assert cli_main(["run", "--gains", "default", "--duration", "0.5", "--quiet", "--no-plots",
                     "--out", str(tmp_path / "b")]) == 0
    a = json.loads((tmp_path / "a" / "summary.json").read_text())
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    for k in ("wall_time_s",):
        a.pop(k), b.pop(k)
    assert a == b
    scn = yaml.safe_load((tmp_path / "a" / "scenario.yaml").read_text())
    assert scn["gains"] == "from_file" and scn["gain_presets"]["from_file"]["theorem1"] == GAINS


def test_a_gains_file_changes_the_run(tmp_path: Path) -> None:
    p = _gains_file(tmp_path, gamma_k=[0.0, 0.0], Gamma=[0.0])
    assert cli_main(["run", "--gains", str(p), "--duration", "0.5", "--quiet", "--no-plots",
                     "--set", "startup.identify_kinematics=false",  # estimates as given
                     "--out", str(tmp_path / "a")]) == 0
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["estimates"] == s["initial_estimates"]  # no adaptation with zero rates


@pytest.mark.parametrize("over, match", [
    ({"rho": -1.0}, r"rho=-1.0 out of range: allowed \[0, 1000\]"),
    ({"K1": [0.0, 10.0]}, r"K1=0.0 out of range: allowed \[1e-06"),
    ({"delta": "fast"}, "delta='fast' must be finite numbers"),
])
def test_a_gains_file_with_a_bad_gain_is_refused_naming_it(
        tmp_path: Path, over: dict, match: str, capsys: pytest.CaptureFixture) -> None:
    p = _gains_file(tmp_path, **over)
    with pytest.raises(GainsFileError, match=match):
        load_gains_file(p)
    assert cli_main(["run", "--gains", str(p), "--quiet", "--no-plots",
                     "--out", str(tmp_path / "o")]) == 2
    assert "--gains" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_gains_file_robot_controller_and_keys_are_checked(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture) -> None:
    p = tmp_path / "g.yaml"
    p.write_text(yaml.safe_dump({"robot": "diamond", "controller": "theorem1", "gains": GAINS}))
    assert cli_main(["run", "--gains", str(p), "--quiet", "--no-plots"]) == 2
    assert "gains for robot diamond; this run's robot is kamal" in capsys.readouterr().err
    p.write_text(yaml.safe_dump({"robot": "kamal", "controller": "theorem1",
                                 "gains": {k: v for k, v in GAINS.items() if k != "rho"}}))
    with pytest.raises(GainsFileError, match=r"differs in \['rho'\]"):
        load_gains_file(p)
    p.write_text(yaml.safe_dump({"robot": "kamal", "controller": "theorem1", "gains": GAINS}))
    assert cli_main(["run", "--gains", str(p), "--controller", "nominal", "--quiet",
                     "--no-plots"]) == 2
    assert "holds theorem1 gains; --controller nominal" in capsys.readouterr().err
    assert cli_main(["run", "--gains", str(tmp_path / "missing.yaml"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--gains file" in err and "missing.yaml" in err and "cannot read it" in err


@pytest.mark.parametrize("over, match", [
    ({"search": {"kappa": {"range": [0.1, 1.0]}}}, "'kappa' is not a gain"),
    ({"search": {"rho": {"range": [0.5, 5000.0]}}}, r"outside the allowed \[0, 1000\]"),
    ({"search": {"rho": {"range": [0.0, 1.0], "log": True}}}, "log range needs lo > 0"),
    ({"start": "fast"}, "start='fast'"),
    ({"compare": ["nope"]}, "compare names 'nope'"),
    ({"objective": {"quantile": 2.0}}, r"quantile=2.0: allowed \[0, 1\]"),
    ({"scenarios": {"axes": {"sensors.camera_noise_m": [1.0]}}}, "axis 'sensors.camera_noise_m'"),
])
def test_a_bad_tune_spec_is_refused_naming_the_key(over: dict, match: str) -> None:
    with pytest.raises(SweepSpecError, match=match):
        parse_tune_spec({**SPEC, **over})


def test_tune_writes_gains_no_worse_than_its_start_and_the_report(tmp_path: Path) -> None:
    pytest.importorskip("optuna")
    spec = parse_tune_spec(json.loads(json.dumps(SPEC)))
    res = run_tune(spec, tmp_path, jobs=1)
    assert len(res.trials) == 3
    assert res.trials[0]["rho"] == 1.0 and res.trials[0]["gamma_k"] == 0.2  # the start preset
    assert res.best["objective"] <= res.start["objective"]
    assert res.best["objective"] == min(t["objective"] for t in res.trials)
    assert "paper" in res.compare
    g = load_gains_file(tmp_path / "best_gains.yaml")
    assert g["gains"]["rho"] == res.best_gains["rho"]
    # the written gains reproduce the best trial's objective through paradapt run's path
    spec2 = parse_tune_spec(json.loads(json.dumps(SPEC)))
    from paradapt.tune import evaluate_gains

    again, _ = evaluate_gains(spec2, g["gains"], tmp_path / "fresh", "local", 1, None)
    assert again["objective"] == res.best["objective"]
    for f in ("trials.csv", "best_so_far.png", "report.md", "chosen_sweep/results.csv"):
        assert (tmp_path / f).stat().st_size > 0
    report = (tmp_path / "report.md").read_text()
    assert "preset paper" in report and "start preset default" in report
