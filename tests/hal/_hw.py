"""Helpers of the hardware-backend tests: build a short scenario and run it on a rig."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hal.runlog import read_log
from paradapt.backends import open_hardware_rig
from paradapt.experiment import build, run_built
from paradapt.scenario import load_scenario


def built(backend: str, duration_s: float = 1.0, overrides: list[str] | None = None) -> Any:
    return build(load_scenario(duration_s=duration_s, backend=backend, overrides=overrides or []))


def run_hw(tmp_path: Path, backend: str, opts: dict[str, Any], duration_s: float = 1.0,
           overrides: list[str] | None = None) -> tuple[dict, dict, Any, Any]:
    """(summary, log, rig, clock) of one run."""
    b = built(backend, duration_s, overrides)
    rig, clock = open_hardware_rig(b, b.scenario, opts)
    s = run_built(b, tmp_path, rig=rig, clock=clock)
    return s, read_log(tmp_path / "log.csv"), rig, clock


def fault_time(fault: str) -> float:
    """The t of a fault string 't=0.503 s: ...'."""
    return float(fault.split("=", 1)[1].split(" ", 1)[0])
