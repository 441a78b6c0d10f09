"""The paradapt command: run, compare, bench, and refusals before anything runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from paradapt.cli import main


def test_run_writes_summary_log_and_plots(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    out = tmp_path / "r"
    assert main(["run", "--duration", "1", "--out", str(out), "--quiet"]) == 0
    for name in ("summary.json", "log.csv", "scenario.yaml", "error.png", "path.png",
                 "efforts.png", "estimates.png"):
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    assert s["controller"] == "theorem1" and s["backend"] == "sim" and s["duration_s"] == 1.0
    text = capsys.readouterr().out
    assert "steady-state RMS error" in text and str(out) in text


def test_run_set_override_reaches_the_summary(tmp_path: Path) -> None:
    out = tmp_path / "r"
    assert main(["run", "--duration", "0.5", "--out", str(out), "--quiet", "--no-plots",
                 "--set", "sensors.camera_noise_m=2e-4", "--seed", "3"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["sensor_model"]["camera_noise_m"] == 2e-4 and s["seed"] == 3


@pytest.mark.parametrize("argv,message", [
    (["run", "--set", "effort.limit_hi=120"], "effort.limit_hi=120 exceeds the kamal drive rating"),
    (["run", "--set", "bogus=1"], "unknown scenario key 'bogus'"),
    (["run", "--duration", "0"], "duration_s=0.0 out of range"),
    (["run", "--backend", "nope"], "backend='nope' not allowed"),
])
def test_bad_configuration_is_refused_with_exit_2(argv, message, capsys, tmp_path) -> None:  # noqa: ANN001
    assert main([*argv, "--out", str(tmp_path / "x")]) == 2
    import re

    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "x" / "log.csv").exists()


def test_limit_above_drive_rating_is_refused(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    code = main(["run", "--set", "effort.limit_hi=90", "--set", "effort.u_max=85",
                 "--out", str(tmp_path / "x")])
    assert code == 2
    assert "exceeds the kamal drive rating 80 N; allowed: <= 80" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_compare_prints_a_table_of_the_default_controllers(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    assert main(["compare", "--duration", "1", "--out", str(tmp_path), "--quiet"]) == 0
    text = capsys.readouterr().out
    lines = [ln for ln in text.splitlines() if ln.startswith("| ")]
    assert [ln.split("|")[1].strip() for ln in lines[1:]] == [
        "theorem1", "theorem1_friction", "remark1", "nominal"]
    s = json.loads((tmp_path / "summaries.json").read_text())
    assert s["theorem1"]["friction"] == {}
    fr = s["theorem1_friction"]["friction"]
    assert fr["terms"] == ["drive"] and sorted(fr["estimates"]) == sorted(fr["plant"]) == [
        f"{k}_{i}" for k in ("coulomb", "viscous") for i in (1, 2, 3)]
    assert (tmp_path / "table.md").exists() and (tmp_path / "error.png").exists()


def test_bench_reports_its_sections(tmp_path: Path) -> None:
    out = tmp_path / "b.json"
    assert main(["bench", "--quick", "--only", "control_step,control_step_friction", "--json",
                 str(out)]) == 0
    rep = json.loads(out.read_text())
    keys = {"median_us", "p99_us", "baseline_median_us", "speedup"}
    assert keys <= set(rep["control_step"])
    assert set(rep["control_step_friction"]) == {"scenario_terms", "every_term"}
    for part in rep["control_step_friction"].values():
        assert keys <= set(part) and part["samples"] == 2000
    assert main(["bench", "--only", "nosuch"]) == 2


def test_no_command_prints_help(capsys) -> None:  # noqa: ANN001
    assert main([]) == 2
    assert "run" in capsys.readouterr().out


def test_inject_without_simulated_firmware_is_refused(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    assert main(["run", "--inject", "drive-fault@1", "--out", str(tmp_path / "x")]) == 2
    assert "--inject needs the simulated drive firmware" in capsys.readouterr().err


def test_unwritable_output_directory_is_refused(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["run", "--duration", "0.1", "--out", str(blocker / "sub")]) == 2
    assert "is a file, so the directory cannot be created under it" in capsys.readouterr().err


def test_summary_from_the_run_equals_the_summary_of_its_log(tmp_path: Path) -> None:
    """The summary is computed from the rows as the loop logged them (no re-reading of
    log.csv); the same metrics computed from log.csv agree to the CSV's 9 digits."""
    import numpy as np

    from hal.runlog import read_log
    from paradapt.experiment import LoopResult, build, summarize
    from paradapt.scenario import load_scenario

    out = tmp_path / "r"
    assert main(["run", "--duration", "6", "--quiet", "--no-plots", "--no-mcap", "--out",
                 str(out)]) == 0
    got = json.loads((out / "summary.json").read_text())
    b = build(load_scenario(duration_s=6.0))
    ref = summarize(b, LoopResult(0, None), read_log(out / "log.csv"), 0.0, None)
    for key in ("rms_error", "steady_rms_error", "max_error", "steady_max_error", "itae"):
        # the log's positions have 9 significant digits: 1e-8 m above 1 m
        np.testing.assert_allclose(got[key], ref[key], rtol=0, atol=2e-8, err_msg=key)
        assert np.all(np.array(got[key]) > 1e-6)  # the errors are not zero: a real check
    for key in ("tension_min_n", "tension_max_n"):
        np.testing.assert_allclose(got[key], ref[key], rtol=1e-8, atol=0, err_msg=key)
