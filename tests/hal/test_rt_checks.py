"""The real-time tests' outcome check (tests/hal/_rt.py) can fail: a wrong reason, or a
stall stop the run did not measure a stall for, is refused."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.hal._rt import check_realtime_run


def _run_dir(tmp_path: Path, faults: list[str], t: list[float], late_us: float = 5.0) -> Path:
    (tmp_path / "summary.json").write_text(json.dumps({"faults": faults}))
    (tmp_path / "run.json").write_text(json.dumps({"loop": {"overruns": 0}, "firmware": {},
                                                        "log_sync_flushes": 0}))
    rows = "".join(f"{v},10.0,{late_us},100.0\n" for v in t)
    (tmp_path / "log.csv").write_text("t_s,u1_n,late_us,cycle_us\n" + rows)
    return tmp_path


def test_a_clean_run_passes(tmp_path: Path) -> None:
    _, stalls = check_realtime_run(_run_dir(tmp_path, [], [0.0, 0.001, 0.002]))
    assert stalls == []


def test_a_stall_stop_after_a_measured_stall_is_accepted(tmp_path: Path) -> None:
    fault = "t=0.050 s: stale encoder feedback: 4 cycles without a sample (limit 3)"
    _, stalls = check_realtime_run(_run_dir(tmp_path, [fault], [0.0, 0.001, 0.045]))
    assert stalls == [fault]


def test_a_stall_stop_without_a_stall_is_refused(tmp_path: Path) -> None:
    fault = "t=0.003 s: stale encoder feedback: 4 cycles without a sample (limit 3)"
    with pytest.raises(AssertionError, match="without a measured stall"):
        check_realtime_run(_run_dir(tmp_path, [fault], [0.0, 0.001, 0.002]))


def test_a_stall_stop_after_cycles_that_never_slept_is_accepted(tmp_path: Path) -> None:
    fault = "t=0.004 s: stale encoder feedback: 4 cycles without a sample (limit 3)"
    d = _run_dir(tmp_path, [fault], [0.0, 0.001, 0.002, 0.003], late_us=300.0)
    log = (d / "log.csv").read_text().replace(",100.0\n", ",800.0\n")
    (d / "log.csv").write_text(log)  # 300 µs late + 800 µs of work: never slept
    assert check_realtime_run(d)[1] == [fault]


def test_a_drift_stop_needs_a_long_stall(tmp_path: Path) -> None:
    fault = "t=0.010 s: encoders: encoder 1 jumped 30.0 mm in at most 2 ms (limit 5 m/s)"
    with pytest.raises(AssertionError, match="without a measured stall of 10 ms"):
        check_realtime_run(_run_dir(tmp_path, [fault], [0.0, 0.001, 0.006]))
    check_realtime_run(_run_dir(tmp_path, [fault], [0.0, 0.001, 0.2]))


def test_a_wrong_reason_is_refused_even_after_a_stall(tmp_path: Path) -> None:
    with pytest.raises(AssertionError, match="wrong fault reason"):
        check_realtime_run(_run_dir(tmp_path, ["t=0.2 s: drives: sent 0 of 3 command frames"],
                                    [0.0, 0.001, 0.2]))
    check_realtime_run(_run_dir(tmp_path, ["t=0.2 s: drive 1 is no longer ENABLED"],
                                [0.0, 0.001, 0.002]), expected="no longer ENABLED")
