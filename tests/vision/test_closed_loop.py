"""`paradapt run --tracker vision` closes the Kamal-ol-molk loop from
rendered pixels (default scenario, Theorem 1) with ≤ 2 mm steady-state RMS per axis."""

from __future__ import annotations

import json

import numpy as np
import pytest

from paradapt.cli import EXIT_OK, main


@pytest.mark.slow  # ~9 s: calibration from rendered views + 2000 rendered stereo pairs
def test_run_with_vision_tracker_meets_2mm(tmp_path) -> None:
    out = tmp_path / "run"
    status = main(["run", "--tracker", "vision", "--no-plots", "--quiet", "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert status == EXIT_OK
    assert summary["faults"] == []
    rms = np.asarray(summary["steady_rms_error"])
    assert rms.shape == (2,) and np.all(rms <= 2e-3)
