"""Helpers of the cia402 tests: a short scenario on the cia402 rig (paradapt's composer)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hal.runlog import read_log
from paradapt.backends import open_for_scenario
from paradapt.experiment import build, run_built
from paradapt.scenario import load_scenario


def built402(duration_s: float = 1.0, overrides: list[str] | None = None) -> Any:
    return build(load_scenario(duration_s=duration_s, backend="cia402", overrides=overrides or []))


def open402(opts: dict[str, Any], duration_s: float = 1.0,
            overrides: list[str] | None = None) -> tuple[Any, Any, Any]:
    """(built, rig, clock) of the cia402 backend with ``opts``."""
    b = built402(duration_s, overrides)
    rig, clock = open_for_scenario(b, b.scenario, opts)
    return b, rig, clock


def run402(tmp_path: Path, opts: dict[str, Any], duration_s: float = 1.0,
           overrides: list[str] | None = None) -> tuple[dict, dict, Any]:
    """(summary, log, rig) of one run."""
    b, rig, clock = open402(opts, duration_s, overrides)
    s = run_built(b, tmp_path, rig=rig, clock=clock)
    return s, read_log(tmp_path / "log.csv"), rig
