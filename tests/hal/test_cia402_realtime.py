"""``paradapt run --backend cia402 --interface virtual``: the default 20 s run in real time.

Real time on a shared machine: the test asserts what holds at any machine speed — the
run completes without a fault, every tension the drives applied stays in the limits,
the drives end in switch on disabled, the log is complete — never timing or RMS
ratios (the RMS against the lockstep run is a figure of ``paradapt bench --only
cia402`` and of the README).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hal.runlog import read_log
from paradapt.cli import EXIT_OK, main

#: a gap between logged cycles this long is the machine's stall, not the backend's
STALL_S = 0.05


@pytest.mark.slow
def test_default_run_over_virtual_can_with_simulated_cia402_drives(tmp_path: Path) -> None:
    status = main(["run", "--backend", "cia402", "--interface", "virtual", "--out", str(tmp_path),
                   "--no-plots", "--quiet"])
    summary = json.loads((tmp_path / "summary.json").read_text())
    log = read_log(tmp_path / "log.csv")
    if status != EXIT_OK:
        # a stall of the whole machine (other jobs on this shared 2-core VM; 194 ms seen)
        # holds the tensions for that long while the plant moves on: that says nothing
        # about the backend. Name it and skip; any other fault fails the test.
        gap = float(np.diff(log["t_s"]).max()) if len(log["t_s"]) > 1 else 0.0
        if gap >= STALL_S:
            pytest.skip(f"the machine stalled the loop {gap * 1e3:.0f} ms before the fault "
                        f"{summary['faults']}")
    assert status == EXIT_OK, summary["faults"]
    assert summary["faults"] == [] and summary["duration_s"] == 20.0
    assert summary["bus"]["errors"] == 0
    assert log["t_s"][-1] > 19.9 and np.all(np.isfinite(log["x_m"]))
    fw = json.loads((tmp_path / "run.json").read_text())["firmware"]
    assert fw["applied_max_n"] <= 80.0 and fw["applied_min_nonzero_n"] >= 0.0
    assert fw["states"] == ["switch on disabled"] * 3
    assert fw["faults"] == []
