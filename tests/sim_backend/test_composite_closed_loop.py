"""The composite corrective term in closed loop (docs/paper/elastic-cables.md): on soft
cables with the winch's inertia, where the rigid law's steady error exceeds 1 mm, the term
brings it below 1 mm; with the term off the run is the rigid law's, bit for bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from control.composite import Composite
from paradapt.experiment import build, run_built
from paradapt.scenario import ScenarioError, load_scenario

#: the lab preset's cables and drum (EA 2·10⁴ N, 2·10⁻⁴ s, 0.3 m, J = 1·10⁻³ kg·m²: 1.1 kg
#: at each cable) on the default scenario, every other effect off
SOFT = ["plant.cable_ea_n=2e4", "plant.cable_damping_s=2e-4", "plant.cable_extra_length_m=0.3",
        "plant.drum_inertia_kgm2=1e-3"]
#: the gain of the figure: K_f ≈ 0.9 m_d / period (m_d = J/r² = 1.1 kg, 1 ms)
GAIN = ["composite.gain_n_s_per_m=1000"]


def _run(tmp_path: Path, name: str, sets: list[str]) -> dict:
    return run_built(build(load_scenario(overrides=sets)), tmp_path / name)


@pytest.mark.slow
def test_the_composite_term_brings_soft_cables_with_drum_inertia_below_1_mm(tmp_path: Path) -> None:
    """Seed 0, 20 s, Theorem 1: rigid law 14.5 / 17.5 mm steady RMS; with K_f = 1000 N·s/m
    0.15 / 0.14 mm (docs/paper/elastic-cables.md)."""
    rigid = _run(tmp_path, "rigid", SOFT)
    comp = _run(tmp_path, "composite", SOFT + GAIN)
    assert rigid["faults"] == [] and min(rigid["steady_rms_error"]) > 1e-3, rigid
    assert comp["faults"] == [] and max(comp["steady_rms_error"]) <= 1e-3, comp
    assert max(comp["max_error"]) <= 10e-3, comp


def test_the_composite_term_cuts_the_drum_inertias_error_in_a_short_run(tmp_path: Path) -> None:
    """The same case over 4 s (the ramp-in and the first lobe of the figure eight): the
    term cuts the RMS error by more than 10x."""
    rigid = _run(tmp_path, "rigid", SOFT + ["duration_s=4"])
    comp = _run(tmp_path, "composite", SOFT + GAIN + ["duration_s=4"])
    assert rigid["faults"] == [] and comp["faults"] == []
    r, c = np.asarray(rigid["rms_error"]), np.asarray(comp["rms_error"])
    assert np.all(c * 10 < r), (r, c)


def test_with_the_term_off_the_run_is_the_rigid_laws_bit_for_bit(tmp_path: Path) -> None:
    """The law wrapped with gain 0 gives the same log as the law alone (soft cables, so
    the encoders and the estimator differ from the rigid case), and the scenario's gain 0
    builds the law itself, unwrapped."""
    sets = SOFT + ["duration_s=1.5"]
    plain = build(load_scenario(overrides=sets))
    assert not isinstance(plain.law, Composite)
    wrapped = build(load_scenario(overrides=sets))
    wrapped.law = Composite(wrapped.law, 0.0, 100.0)  # type: ignore[assignment]
    s1 = run_built(plain, tmp_path / "plain")
    s2 = run_built(wrapped, tmp_path / "wrapped")
    assert s1["faults"] == [] and s1["steady_rms_error"] == s2["steady_rms_error"]
    assert (tmp_path / "plain" / "log.csv").read_bytes() == \
        (tmp_path / "wrapped" / "log.csv").read_bytes()
    on = build(load_scenario(overrides=sets + GAIN))
    assert isinstance(on.law, Composite) and on.law.gain_n_s_per_m == 1000.0


@pytest.mark.parametrize("sets, needle", [
    (["composite.gain_n_s_per_m=-1"], "composite.gain_n_s_per_m=-1 out of range: allowed [0, 10000]"),
    (["composite.rate_bandwidth_hz=500"], "must be below half the control rate"),
    (["composite.kinematic_rate=camera"], "allowed: reference, observer"),
])
def test_bad_composite_keys_are_refused(sets: list[str], needle: str) -> None:
    with pytest.raises(ScenarioError, match=needle.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(overrides=sets)


def test_the_term_is_refused_on_a_robot_without_cables() -> None:
    with pytest.raises(ScenarioError, match="for elastic cables; diamond has revolute"):
        build(load_scenario(robot="diamond", overrides=["composite.gain_n_s_per_m=10"]))
