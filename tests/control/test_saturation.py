"""Adaptation under saturation: the tension limit drops to 3 N for 2 s of the
default Kamal-ol-molk run, which makes the demanded wrench infeasible for about half of
the cycles of that stretch (the platform sags by up to 0.17 m).

Documented bound (docs/paper/gains.md, "Gains", ``adaptation`` in kamal.yaml): with ``freeze`` the
estimates do not move in a clipped or infeasible cycle nor for ``hold_after_clip_s``
after it, so across a stretch whose clipped cycles recur within that hold they stay
*exactly* at their pre-clip values (bound 0). Integrating as printed moves them by
6 / 15 / 34 % (c, d, m) in the same stretch.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from control.laws import LawState, Theorem1Fast
from control.types import Command, Measurement, Reference
from hal.runlog import read_log
from paradapt.experiment import build, run_built
from paradapt.scenario import load_scenario

WINDOW_S = (4.0, 6.0)
LOW_N = 3.0


class LowLimitWindow(Theorem1Fast):
    """The default law whose tension bound (distribution and final saturation) is LOW_N
    inside WINDOW_S: a drive limit that clips for a stretch of the trajectory."""

    def update(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: LawState) -> tuple[Command, LawState]:
        if not WINDOW_S[0] <= t < WINDOW_S[1]:
            return super().update(t, dt, meas, ref, state)
        keep = self._eff
        self._eff = (keep[0], LOW_N, keep[2], keep[3], keep[4], (LOW_N,) * 3)
        try:
            return super().update(t, dt, meas, ref, state)
        finally:
            self._eff = keep


def _run(tmp_path: Path, mode: str) -> tuple[dict, dict, float]:
    # the sustained-saturation stop off: with freeze the stretch's ~1000 clipped cycles
    # (the others held) would end the run (docs/safety/supervisor-checks.md); this file
    # studies the adaptation through the stretch and after it
    b = build(load_scenario("kamal", overrides=["duration_s=16",
                                                f"adaptation.on_saturation={mode}",
                                                "safety.saturated_cycles=0"]))
    law = b.law
    windowed = LowLimitWindow(law.robot, law.gains, law.effort, law.theta_k0, law.theta_m0,
                              law.box_k, law.box_m, adapt=law.adapt,
                              theta_k_nom=law.theta_k_nom, theta_m_nom=law.theta_m_nom)
    s = run_built(dataclasses.replace(b, law=windowed), tmp_path)
    return s, read_log(tmp_path / "log.csv"), law.adapt.hold_after_clip_s


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[dict, dict, float]]:
    return {m: _run(tmp_path_factory.mktemp(m), m) for m in ("freeze", "integrate")}


def _clipped(log: dict) -> np.ndarray:
    return np.flatnonzero(log["saturated"].astype(bool) | (log["feasible"] == 0))


def test_the_window_clips_for_a_stretch_and_only_there(runs) -> None:  # noqa: ANN001
    for _, log, _ in runs.values():
        t = log["t_s"]
        idx = _clipped(log)
        assert len(idx) > 500  # about half of the 2 000 cycles of the stretch
        assert WINDOW_S[0] <= t[idx[0]] and t[idx[-1]] < WINDOW_S[1]


def test_freeze_holds_the_estimates_at_their_pre_clip_values(runs) -> None:  # noqa: ANN001
    s, log, hold_s = runs["freeze"]
    t = log["t_s"]
    idx = _clipped(log)
    assert hold_s == 1.0  # the shipped default
    assert np.max(np.diff(t[idx])) < hold_s  # the clips recur within the hold
    k0 = idx[0]
    held = (t >= t[k0]) & (t <= t[idx[-1]] + hold_s - 2e-3)
    for name in ("est_c", "est_d", "est_m"):
        v = log[name]
        assert np.all(v[held] == v[k0 - 1]), name  # bound 0: not one bit moves
    # after the hold the adaptation resumes
    after = t > t[idx[-1]] + hold_s + 0.5
    assert np.any(log["est_m"][after] != log["est_m"][k0 - 1])
    assert s["faults"] == []


def test_integrating_through_the_clip_moves_the_estimates(runs) -> None:  # noqa: ANN001
    """The contrast that makes the test above mean something: as printed, the estimates
    integrate the error the clipping causes."""
    _, log, _ = runs["integrate"]
    idx = _clipped(log)
    k0, k1 = idx[0], idx[-1]
    for name, at_least in (("est_c", 0.03), ("est_d", 0.08), ("est_m", 0.2)):
        v = log[name]
        assert np.max(np.abs(v[k0:k1 + 1] - v[k0 - 1])) > at_least * v[k0 - 1], name


def test_tracking_recovers_after_the_stretch(runs) -> None:  # noqa: ANN001
    s, log, _ = runs["freeze"]
    t = log["t_s"]
    e = np.column_stack([log["x_true_m"] - log["x_d_m"], log["y_true_m"] - log["y_d_m"]])
    window = (t >= WINDOW_S[0]) & (t < WINDOW_S[1])
    assert np.max(np.abs(e[window])) > 0.05  # the stretch really disturbs the platform
    last = t > t[-1] - 2.0
    rms = np.sqrt(np.mean(e[last] ** 2, axis=0))
    assert np.all(rms < 2e-4), rms  # measured 0.050 / 0.087 mm
    assert s["faults"] == []
