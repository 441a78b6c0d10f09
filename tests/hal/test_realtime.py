"""The default 20 s experiment in real time over virtual CAN and over the pty serial
link (tests that hold on a slower machine).

Real time on a shared machine: these tests assert only what holds at any speed — the
run completes, leaves a valid summary, run.json and log, every tension the simulated
drives applied is inside the limits, and every fault it reports is a correct one (a
stall stop only when the run measured a stall: :mod:`tests.hal._rt`). How well it
tracks against lockstep, how many cycles ran and how late they woke are figures of
``paradapt bench --only realtime_runs,loop``, not assertions: the lockstep tests assert
the tracking (tests/hal/test_loop.py, test_faults_can.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from paradapt.backends import open_hardware_rig
from paradapt.experiment import build, run_built
from paradapt.scenario import load_scenario
from tests.hal._rt import check_realtime_run


@pytest.mark.slow
def test_default_run_over_virtual_can_in_real_time(tmp_path: Path) -> None:
    # the default scenario for 6 s: what holds at any machine speed needs no more of it
    b = build(load_scenario(backend="can", duration_s=6.0))
    rig, clock = open_hardware_rig(b, b.scenario, {"interface": "virtual"})
    assert clock.realtime and rig.lockstep is None
    run_built(b, tmp_path, rig=rig, clock=clock)
    s = check_realtime_run(tmp_path)
    assert s["loop"]["cycles"] > 0
    # the simulated firmware shares the loop's CPU: the loop spins 50 µs, not 200
    assert json.loads((tmp_path / "run.json").read_text())["loop"]["spin_us"] == 50.0
    p = rig.info["plant"]
    assert p.applied_max_n <= 80.0 and p.applied_min_nonzero_n >= 0.0


@pytest.mark.slow
def test_default_run_over_the_pty_serial_link_in_real_time(tmp_path: Path) -> None:
    """``paradapt run --backend serial --port sim``: the firmware in its own process
    behind a pseudo-terminal, everything on one CPU (hal/backends/serial.py)."""
    b = build(load_scenario(backend="serial", duration_s=6.0))
    rig, clock = open_hardware_rig(b, b.scenario, {"port": "sim"})
    run_built(b, tmp_path, rig=rig, clock=clock)
    s = check_realtime_run(tmp_path)
    assert s["loop"]["cycles"] > 0
    cfg = rig.info["config"]
    hi, lo_nonzero, calls = rig.info["truth_shm"].applied()
    assert calls > 0 and hi <= cfg.tension_max_n and lo_nonzero >= cfg.tension_min_n
