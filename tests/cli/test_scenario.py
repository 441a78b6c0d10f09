"""Scenario loading, overrides and refusals."""

from __future__ import annotations

import pytest

from paradapt.scenario import ScenarioError, load_scenario


def test_default_scenario_is_the_paper_experiment() -> None:
    s = load_scenario()
    assert (s.robot, s.controller, s.backend, s.duration_s, s.rate_hz) == (
        "kamal", "theorem1", "sim", 20.0, 1000.0)
    assert s.trajectory["kind"] == "figure_eight"
    # the estimates start at the nominal values; the simulated robot is built off them
    # (c, d ±2 %, m ±10 %, drawn per seed) and its home lengths measured to 1 mm
    assert all(v == 0.0 for v in s.initial_error.values())
    assert (s.as_built["mode"], s.as_built["kinematic"], s.as_built["dynamic"]) == (
        "drawn", 0.02, 0.10)
    assert (s.sensors["home_lengths"], s.sensors["home_error_m"]) == ("measured", 1e-3)
    # boxes centred on the nominal values, per parameter kind
    assert s.projection == {"kinematic": 0.15, "dynamic": 0.3, "zero_halfwidth": 0.0}
    assert s.effort["limit_hi"] == 80.0


def test_overrides_reach_sections_and_parse_numbers() -> None:
    s = load_scenario(overrides=["sensors.camera_noise_m=3e-4", "effort.mu1=0.5",
                                 "gain_presets.default.theorem1.K2=[60, 60]"], duration_s=3.0)
    assert s.sensors["camera_noise_m"] == 3e-4
    assert s.effort["mu1"] == 0.5
    assert s.law_gains()["K2"] == [60, 60]
    assert s.duration_s == 3.0


@pytest.mark.parametrize("item,message", [
    ("foo=1", "unknown scenario key 'foo'"),
    ("sensors.colour=1", "unknown scenario key 'sensors.colour'"),
    ("sensors.camera_noise_m=5", r"sensors.camera_noise_m=5 out of range: allowed \[0, 0.1\] m"),
    ("duration_s=-1", r"duration_s=-1 out of range: allowed \[0.01, 86400\] s"),
    ("rate_hz=abc", r"rate_hz='abc' must be a finite number in \[10, 10000\] Hz"),
    ("controller=lqr", "controller='lqr' not allowed; allowed: theorem1, remark1, nominal, pd"),
    ("gains=fast", "gains='fast' unknown; presets: default, paper"),
    ("effort.u_min=90", "effort.u_min=90 must be below effort.u_max=80"),
    ("effort.limit_hi=70", "effort bounds must nest"),
    ("rate_hz=1050", "must be a multiple of sensors.camera_rate_hz"),
    ("initial_error.c=0.9", r"initial_error.c=0.9 out of range: allowed \[-0.5, 0.5\]"),
    ("noequals", "expected KEY=VALUE"),
])
def test_bad_values_are_refused_with_the_key_and_range(item: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        load_scenario(overrides=[item])


def test_unreadable_scenario_file_is_refused(tmp_path) -> None:  # noqa: ANN001
    with pytest.raises(ScenarioError, match=r"scenario file .*missing.yaml.: cannot read it"):
        load_scenario(path=tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot: [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid YAML"):
        load_scenario(path=bad)
