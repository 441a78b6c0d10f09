"""Start-up: identification at the homing pose, the ramp-in of the reference,
and the figures of the default and the paper-gains runs, in lockstep with seed 0."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from control.robots.kamal import KamalOlMolk
from control.startup import kinematic_identifier, ramp_in
from control.trajectories import figure_eight
from paradapt.experiment import build, run_built
from paradapt.scenario import load_scenario
from tests.hal._hw import run_hw

ROBOT = KamalOlMolk()
TRUE = ROBOT.true_parameters()
#: the experiment these figures were measured on (and the docs quote): the simulated
#: robot is its description, the home lengths exact, the estimates 10 % off (the paper's
#: start-up problem); the default is now the robot as built, from nominal estimates
AS_DESCRIBED = ["as_built.mode=none", "sensors.home_lengths=exact", "initial_error.c=0.1",
                "initial_error.d=-0.1", "initial_error.m=0.1"]


@pytest.mark.parametrize("x", [(0.8, 0.82), (0.4, 0.3), (1.7, 1.5), (1.0, 0.82)])
def test_kamal_identification_from_the_camera_and_the_measured_lengths(x) -> None:  # noqa: ANN001
    ident = kinematic_identifier(ROBOT)
    assert ident is not None
    q = ROBOT.actuator_positions(np.array(x), TRUE)
    np.testing.assert_allclose(ident(x, q), TRUE.kin, rtol=1e-12)
    # 0.1 mm of camera noise moves c, d by about as much: 0.01 %, not 10 %
    rng = np.random.default_rng(0)
    noisy = np.array(x) + rng.normal(0.0, 1e-4, 2)
    np.testing.assert_allclose(ident(noisy, q), TRUE.kin, rtol=3e-4)


def test_the_diamond_has_no_identification_at_its_degenerate_home_pose() -> None:
    from control.robots.diamond import ArasDiamond

    assert kinematic_identifier(ArasDiamond()) is None


def test_ramp_in_starts_at_rest_and_has_exact_derivatives() -> None:
    traj = figure_eight()
    ts = np.arange(0.0, 4.0, 1e-4)
    x, xd, xdd = ramp_in(traj.sample_many, ts, 0.5, 1.0)
    p0, _, _ = traj.sample_many(np.array([0.0]))
    hold = ts < 0.5
    np.testing.assert_array_equal(x[hold], np.repeat(p0, hold.sum(), axis=0))
    assert np.all(xd[hold] == 0.0) and np.all(xdd[hold] == 0.0)
    # exact derivatives: central differences of X_d and Ẋ_d
    h = ts[1] - ts[0]
    np.testing.assert_allclose((x[2:] - x[:-2]) / (2 * h), xd[1:-1], atol=1e-6)
    np.testing.assert_allclose((xd[2:] - xd[:-2]) / (2 * h), xdd[1:-1], atol=1e-4)
    # after the ramp: the trajectory, hold + ramp/2 = 1 s late
    after = ts >= 1.5
    p, dp, ddp = traj.sample_many(ts[after] - 1.0)
    np.testing.assert_allclose(x[after], p, atol=1e-12)
    np.testing.assert_allclose(xd[after], dp, atol=1e-12)
    np.testing.assert_allclose(xdd[after], ddp, atol=1e-12)
    with pytest.raises(ValueError, match="must be >= 0 s"):
        ramp_in(traj.sample_many, ts, -1.0, 1.0)


def _run(tmp_path: Path, overrides: list[str]) -> tuple[dict, dict]:
    s = run_built(build(load_scenario("kamal", overrides=overrides)), tmp_path)
    return s, json.loads((tmp_path / "run.json").read_text())


def test_default_run_has_no_lurch_and_still_tracks(tmp_path: Path) -> None:
    """Peak ≤ 10 mm per axis over the whole run (measured 0.22 / 0.46 mm
    on the robot as built, seed 0; 0.19 / 0.87 mm on the robot as described with 10 %
    wrong estimates), steady RMS ≤ 0.1 mm, ĉ, d̂ within 2 % of the plant's c, d."""
    s, run = _run(tmp_path, [])
    assert s["faults"] == []
    assert max(s["max_error"]) <= 0.010, s["max_error"]
    assert max(s["max_error"]) <= 0.002  # what it measures: 2 mm is far from the bar
    assert max(s["steady_rms_error"]) <= 1e-4, s["steady_rms_error"]
    for k in ("c", "d"):
        assert abs(s["estimates"][k] / s["true_parameters"][k] - 1) < 0.02
    # the run started from the nominal estimates and identified the plant's c, d at home
    # (from the measured home lengths: 1 mm errors move them by ~1 mm, 5e-4)
    assert s["initial_estimates"]["c"] == pytest.approx(2.16)
    ident = run["startup"]["identified"]
    for k in ("c", "d"):
        assert abs(ident[k] / s["true_parameters"][k] - 1) < 1e-3
    assert abs(ident["d"] / 1.8 - 1) > 5e-3  # the plant's d, not the drawing's (+1.8 %)
    assert run["startup"]["mode"] == "smooth"


def test_the_papers_start_is_one_key_away(tmp_path: Path) -> None:
    s, run = _run(tmp_path, ["duration_s=1.0", "startup.mode=paper", *AS_DESCRIBED])
    assert run["startup"] == {**run["startup"], "mode": "paper", "identified": None,
                              "hold_s": 0.0, "ramp_s": 0.0}
    assert s["max_error"][0] > 0.025 and s["max_error"][1] > 0.020  # the 3 cm lurch


def test_start_up_is_the_same_over_the_can_backend(tmp_path: Path) -> None:
    """The identification and the ramp live in the law and the reference, so the
    firmware backend (virtual CAN, lockstep) starts the same way."""
    s, log, _, _ = run_hw(tmp_path, "can", {"interface": "virtual", "lockstep": True},
                          duration_s=2.0)
    assert s["faults"] == []
    assert max(s["max_error"]) <= 0.002, s["max_error"]
    assert abs(log["est_c"][0] / s["true_parameters"]["c"] - 1) < 1e-3  # the plant's c


@pytest.fixture(scope="module")
def paper_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    out = {}
    for name, extra in (("paper", []), ("paper_gamma_k_0.2",
                                        ["gain_presets.paper.theorem1.gamma_k=[0.2,0.2]"])):
        out[name] = run_built(build(load_scenario("kamal", overrides=["gains=paper", *extra,
                                                                      *AS_DESCRIBED])),
                              tmp_path_factory.mktemp(name))
    return out


def _at_edge(s: dict) -> list[str]:
    b = build(load_scenario("kamal", overrides=["gains=paper"]))
    lo = [*b.law.box_k[0], *b.law.box_m[0]]
    hi = [*b.law.box_k[1], *b.law.box_m[1]]
    names = [*b.robot.kin_names, *b.robot.dyn_names]
    return [n for n, a, z in zip(names, lo, hi, strict=True)
            if min(abs(s["estimates"][n] - a), abs(s["estimates"][n] - z)) < 1e-9]


def test_paper_gains_figures(paper_runs) -> None:  # noqa: ANN001
    """docs/paper/gains.md, "Gains": the paper's γ_k = 2 breaks the necessary condition (lag) on y
    (k_a / bound = 1.93 at home), so the estimates oscillate between their box edges
    whatever the saturation handling; it is not saturation (no cycle clips). Measured:
    steady RMS 8.0 / 22.0 mm (was 71.7 / 120.9 mm with boxes about the initial estimates
    and the paper's start); with γ_k = 0.2 and every other paper gain: 0.058 / 0.19 mm."""
    s = paper_runs["paper"]
    assert s["saturations"] == 0
    assert s["stability_conditions"]["(lag)"]["satisfied"] is False
    assert s["stability_conditions"]["(lag)"]["value"] == pytest.approx(1.925, rel=1e-3)
    np.testing.assert_allclose(s["steady_rms_error"], [8.03e-3, 22.04e-3], rtol=0.05)
    assert _at_edge(s) == ["c", "d", "m"]
    tamed = paper_runs["paper_gamma_k_0.2"]
    assert tamed["stability_conditions"]["(lag)"]["satisfied"] is True
    assert max(tamed["steady_rms_error"]) < 5e-4
    assert _at_edge(tamed) == []


def test_diamond_start_up_peak_before_and_after(tmp_path: Path) -> None:
    """docs/paper/gains.md: the ARAS-Diamond's start-up peak, the paper's start 0.124 / 0.140° at 0.011 s
    (its reference starts at π/9 rad/s with the robot at rest), the default hold and
    ramp-in 0.015 / 0.015° (no identification at its degenerate home pose)."""
    peaks = {}
    for mode in ("paper", "smooth"):
        s = run_built(build(load_scenario("diamond", overrides=["duration_s=2",
                                                                f"startup.mode={mode}"])),
                      tmp_path / mode)
        assert s["faults"] == []
        peaks[mode] = np.degrees(s["max_error"])
    assert np.all(peaks["paper"] > 0.1), peaks
    assert np.all(peaks["smooth"] < 0.03), peaks
