"""``paradapt run --backend cia402 --interface virtual``: the default run in real time (6 s).

Real time on a shared machine: the test asserts what holds at any machine speed — the
run completes without a fault, every tension the drives applied stays in the limits,
the drives end in switch on disabled, the log is complete — never timing or RMS
ratios (the RMS against the lockstep run is a figure of ``paradapt bench --only
cia402`` and of the docs).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hal.runlog import read_log
from paradapt.cli import EXIT_OK, main
from tests.hal._rt import check_realtime_run


@pytest.mark.slow
def test_default_run_over_virtual_can_with_simulated_cia402_drives(tmp_path: Path) -> None:
    # the default scenario for 6 s: what holds at any machine speed needs no more of it
    status = main(["run", "--backend", "cia402", "--interface", "virtual", "--out", str(tmp_path),
                   "--duration", "6", "--no-plots", "--quiet"])
    # a stall of the whole machine (other jobs on this shared 2-core VM; 194 ms seen) holds
    # the tensions for that long while the plant moves on: that says nothing about the
    # backend, and skips only when a stall measured before the fault explains it
    summary = check_realtime_run(tmp_path)
    log = read_log(tmp_path / "log.csv")
    assert status == EXIT_OK, summary["faults"]
    assert summary["faults"] == [] and summary["duration_s"] == 6.0
    assert summary["bus"]["errors"] == 0
    assert log["t_s"][-1] > 5.9 and np.all(np.isfinite(log["x_m"]))
    fw = json.loads((tmp_path / "run.json").read_text())["firmware"]
    assert fw["applied_max_n"] <= 80.0 and fw["applied_min_nonzero_n"] >= 0.0
    assert fw["states"] == ["switch on disabled"] * 3
    assert fw["faults"] == []
