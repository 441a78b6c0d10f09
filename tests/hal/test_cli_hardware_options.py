"""paradapt run on the simulated firmware from the command line: --inject, --config, run.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hal.runlog import read_log
from paradapt.cli import main
from tests.hal._rt import check_realtime_run

LAB = Path(__file__).resolve().parents[2] / "deploy" / "kamal-lab.yaml"


def test_injected_drive_fault_from_the_cli_ends_in_safe_stop(tmp_path: Path) -> None:
    out = tmp_path / "r"
    code = main(["run", "--backend", "can", "--interface", "virtual", "--duration", "1",
                 "--inject", "drive-fault@0.3", "--out", str(out), "--quiet", "--no-plots"])
    assert code == 3
    s = json.loads((out / "summary.json").read_text())
    # real time: a stall of the machine before 0.3 s may stop it first, correctly
    check_realtime_run(out, expected="drive 1 is no longer ENABLED: state FAULT", watchdog_s=0.02)
    assert len(s["faults"]) == 1
    log = read_log(out / "log.csv")
    assert 0 < len(log["t_s"]) < 1000
    assert log["u1_n"].max() <= 80.0
    info = json.loads((out / "run.json").read_text())
    assert info["clock"] == "realtime" and info["estimator"] == "encoders"
    assert info["link"]["frames_sent"] > 0
    assert "late_us" in log and "cycle_us" in log
    # over a firmware link the summary adds the loop and bus sections (issue 3)
    from paradapt.experiment import BUS_KEYS, LOOP_KEYS, SUMMARY_KEYS

    assert tuple(s) == (*SUMMARY_KEYS, "loop", "bus")
    assert tuple(s["loop"]) == LOOP_KEYS and tuple(s["bus"]) == BUS_KEYS
    assert s["loop"]["rate_hz"] == 1000.0 and s["loop"]["estimate_between_frames"] == "encoders"
    assert 0 < s["loop"]["cycles"] <= 1000 and s["loop"]["overruns"] >= 0
    assert 0.0 <= s["loop"]["late_p50_s"] <= s["loop"]["late_p99_s"] <= s["loop"]["late_max_s"]
    assert s["bus"]["frames_sent"] == info["link"]["frames_sent"] > 0
    assert s["bus"]["frames_received"] > 0 and s["bus"]["errors"] >= 0
    # the simulated drives kept their own counters, reported beside the host's
    assert info["firmware"]["frames_in"] > 0


def test_config_file_chooses_the_backend(tmp_path: Path) -> None:
    out = tmp_path / "r"
    code = main(["run", "--config", str(LAB), "--interface", "virtual", "--duration", "0.5",
                 "--out", str(out), "--quiet", "--no-plots"])
    # real time with the lab file's 20 ms watchdog: a stall stop is correct, not a failure
    assert code in (0, 3)
    s = check_realtime_run(out, watchdog_s=0.02)  # skips on an explained machine stall
    assert s["backend"] == "can" and code == 0
    # the simulated firmware measures its longest silence from the host (what backs a
    # stale-feedback stop): the host sends every period, so it is at least ~ a period
    fw = json.loads((out / "run.json").read_text())["firmware"]
    assert fw["rx_gap_max_ms"] > 0.0


def test_unknown_injection_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", "--backend", "can", "--interface", "virtual", "--inject", "meteor@1",
                 "--out", str(tmp_path / "x")])
    assert code == 2
    assert "meteor" in capsys.readouterr().err


@pytest.mark.parametrize(("argv", "words"), [
    (["--backend", "can", "--interface", "virtual", "--bitrate", "500000"],
     "bitrate 500000 bit/s cannot carry 3 drives at 1000 Hz"),
    (["--backend", "can", "--interface", "virtual", "--duration", "1", "--inject",
      "drop-feedback@25"], "--inject drop-feedback@25: 25 s is not within the 1 s run; "
     "allowed: [0, 1) s"),
    (["--backend", "can"], "the robot's stereo tracker needs hardware.calibration"),
])
def test_cli_refusals_name_the_value(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                     argv: list[str], words: str) -> None:
    code = main(["run", *argv, "--out", str(tmp_path / "x"), "--quiet", "--no-plots"])
    assert code == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "x" / "summary.json").exists()
