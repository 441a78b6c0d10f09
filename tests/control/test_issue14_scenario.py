"""The scenario keys of issue 14: boxes about the nominal values, the adaptation under
saturation, the start-up, the conditioning limit — documented defaults and refusals."""

from __future__ import annotations

import pytest

from control.projection import box_about_nominal
from paradapt.experiment import build
from paradapt.scenario import ScenarioError, load_scenario, validate


def test_shipped_defaults() -> None:
    k = load_scenario("kamal")
    assert k.projection == {"kinematic": 0.15, "dynamic": 0.3, "zero_halfwidth": 0.0}
    assert k.adaptation == {"on_saturation": "freeze", "hold_after_clip_s": 1.0,
                            "leakage_per_s": 0.0}
    assert k.startup == {"mode": "smooth", "identify_kinematics": True, "hold_s": 0.5,
                         "ramp_s": 1.0, "polarity_check": "auto"}
    assert k.safety["max_condition"] == 50.0
    d = load_scenario("diamond")
    assert d.projection == {"kinematic": 0.2, "dynamic": 0.9, "zero_halfwidth": 2e-4}
    assert d.startup["identify_kinematics"] is False


def test_boxes_are_centred_on_the_nominal_values() -> None:
    b = build(load_scenario("kamal"))
    assert b.law.box_k[0] == pytest.approx((2.16 * 0.85, 1.8 * 0.85))
    assert b.law.box_k[1] == pytest.approx((2.16 * 1.15, 1.8 * 1.15))
    assert (*b.law.box_m[0], *b.law.box_m[1]) == pytest.approx((0.25 * 0.7, 0.25 * 1.3))
    dia = build(load_scenario("diamond"))
    names = dia.robot.dyn_names
    lo, hi = dia.law.box_m
    i = names.index("m1rho1_y")  # nominal 0: an absolute box, not a zero-width one
    assert (lo[i], hi[i]) == pytest.approx((-2e-4, 2e-4))
    assert (*dia.law.box_k[0], *dia.law.box_k[1]) == pytest.approx((0.8, 1.2))


def test_box_about_nominal_refuses_bad_widths() -> None:
    with pytest.raises(ValueError, match=r"fraction=1.5 out of range \[0, 1\)"):
        box_about_nominal([1.0], 1.5)
    with pytest.raises(ValueError, match="half-width"):
        box_about_nominal([0.0], 0.1, -1.0)


@pytest.mark.parametrize(("override", "message"), [
    ("adaptation.on_saturation=hold", "adaptation.on_saturation='hold' not allowed; allowed: "
                                      "freeze, integrate"),
    ("adaptation.leakage_per_s=-1", r"adaptation.leakage_per_s=-1 out of range: allowed \[0, 100\]"),
    ("startup.mode=fast", "startup.mode='fast' not allowed; allowed: smooth, paper"),
    ("startup.ramp_s=-0.5", r"startup.ramp_s=-0.5 out of range"),
    ("startup.identify_kinematics=2", "startup.identify_kinematics=2 must be true or false"),
    ("projection.kinematic=1.2", r"projection.kinematic=1.2 out of range: allowed \[0, 0.99\]"),
    ("safety.max_condition=1", r"safety.max_condition=1 out of range: allowed \[1.5, 1e\+12\]"),
    ("adaptation.sigma=1", "unknown scenario key 'adaptation.sigma'"),
])
def test_bad_values_are_refused_naming_the_key(override: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        load_scenario("kamal", overrides=[override])


def test_an_initial_estimate_outside_its_box_is_refused() -> None:
    scn = load_scenario("kamal", overrides=["initial_error.c=0.2"])
    with pytest.raises(ScenarioError, match=r"initial estimate c=2.592 lies outside its "
                                            r"projection box \[1.836, 2.484\]"):
        build(scn)


def test_an_older_scenario_file_still_loads() -> None:
    """A scenario.yaml written before issue 14: a bare projection fraction, no adaptation
    or startup section, no max_condition — the documented defaults fill in."""
    data = load_scenario("kamal").to_dict()
    for key in ("adaptation", "startup"):
        del data[key]
    data["projection"] = 0.15
    del data["safety"]["max_condition"]
    scn = validate(data)
    assert scn.projection == {"kinematic": 0.15, "dynamic": 0.15, "zero_halfwidth": 0.0}
    assert scn.startup["mode"] == "smooth" and scn.safety["max_condition"] == 50.0
