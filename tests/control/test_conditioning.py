"""One conditioning guard for both Theorem-1 implementations.

Every cycle the law reports cond(Ĵᵀ) in ``Command.condition``; above the limit (or
singular) it forms no inverse, commands the lowest admissible effort and does not adapt,
and the supervisor turns the value into a safe stop whose reason names it. The numpy
implementation and the scalar 1 kHz one must behave identically — no exception type
that depends on the implementation.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from control.laws import AdaptConfig, EffortConfig, Gains, Theorem1, Theorem1Fast
from control.robots.kamal import KamalOlMolk
from control.types import Measurement, Reference
from hal.supervisor import SafetyConfig, Supervisor
from paradapt.experiment import build, run_built
from paradapt.scenario import load_scenario

ROBOT = KamalOlMolk()
TRUE = ROBOT.true_parameters()
GAINS = Gains((10.0, 10.0), (50.0, 50.0), 100.0, 1.0, (1.0,), (0.2, 0.2))
EFFORT = EffortConfig(2.0, 80.0, 0.9, 0.1, (2.0,) * 3, (80.0,) * 3)
BOX_K = ((0.0, 0.0), (3.0, 3.0))
BOX_M = ((0.1,), (0.4,))
LIMIT = 50.0


def _pair(theta_k: tuple[float, float]) -> tuple[Theorem1, Theorem1Fast]:
    args = (ROBOT, GAINS, EFFORT, theta_k, (0.25,), BOX_K, BOX_M)
    ad = AdaptConfig(max_condition=LIMIT)
    return Theorem1(*args, adapt=ad), Theorem1Fast(*args, adapt=ad)


def _step(law: Theorem1 | Theorem1Fast, theta_k: tuple[float, float]):  # noqa: ANN202
    x = (0.8, 0.82)
    q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
    ref = Reference((0.801, 0.819), (0.0, 0.25), (0.0, 0.0))
    meas = Measurement(0.0, x, q)
    st = law.init_state(0.0, 1e-3, meas, ref)
    return law.update(0.0, 1e-3, meas, ref, st._replace(theta_k=theta_k)), st


@pytest.mark.parametrize("scale", [1.0, 0.1, 0.02, 0.0])
def test_both_implementations_report_the_same_condition_and_never_raise(scale: float) -> None:
    """Well-conditioned (1.37), poor (16), above the limit (86) and exactly singular (c = d = 0)."""
    th = (TRUE.kin[0] * scale, TRUE.kin[1] * scale)
    slow, fast = _pair(th)
    (c1, s1), st = _step(slow, th)
    (c2, s2), _ = _step(fast, th)
    if scale == 0.0:
        assert math.isinf(c1.condition) and math.isinf(c2.condition)  # singular for both
    else:
        assert c2.condition == pytest.approx(c1.condition, rel=1e-9)
    np.testing.assert_allclose(c1.u, c2.u, atol=1e-9)
    assert (c1.saturated, c1.feasible) == (c2.saturated, c2.feasible)
    np.testing.assert_allclose(s1.theta_k, s2.theta_k, atol=1e-12)
    np.testing.assert_allclose(s1.theta_m, s2.theta_m, atol=1e-12)
    if scale >= 0.1:
        assert c1.condition < LIMIT  # inverted (at 10 % the distribution is infeasible)
        assert c1.feasible == (scale == 1.0)
    else:
        # above the limit: lowest admissible tension, no adaptation, reported infeasible
        assert c1.condition > LIMIT and not c1.feasible
        np.testing.assert_allclose(c1.u, [2.0, 2.0, 2.0])
        assert s1.theta_k == th and s1.theta_m == st.theta_m


def test_supervisor_turns_the_reported_condition_into_a_fault_naming_it() -> None:
    sup = Supervisor(SafetyConfig((2.0,) * 3, (80.0,) * 3, (80.0,) * 3, (2.0,) * 3,
                                  max_condition=LIMIT))
    slow, _ = _pair((0.0432, 0.036))
    (cmd, _), _ = _step(slow, (0.0432, 0.036))
    reason = sup.check_command(cmd)
    assert reason.startswith(f"ill-conditioned estimated Jacobian: cond(J^T) = {cmd.condition:.4g} ")
    assert "above the limit 50" in reason
    ok, _ = _pair(tuple(TRUE.kin))
    (good, _), _ = _step(ok, tuple(TRUE.kin))
    assert sup.check_command(good) == ""
    singular = dataclasses.replace(cmd, condition=math.inf)
    assert "cond(J^T) = inf (singular) above the limit 50" in sup.check_command(singular)
    with pytest.raises(ValueError, match="max_condition=1.0 must be > 1"):
        SafetyConfig((2.0,) * 3, (80.0,) * 3, (80.0,) * 3, (2.0,) * 3, max_condition=1.0)


def _run_near_singular(tmp_path: Path, fast: bool) -> tuple[dict, dict]:
    """The default scenario with the kinematic estimates pushed to 2 % of nominal
    (cond(Ĵᵀ) = 86 at the homing pose, limit 50) and no start-up identification; the robot
    as described and its home lengths exact, so that the condition number is the one
    computed here (the robot as built moves it to 85.9 on seed 0)."""
    scn = load_scenario("kamal", overrides=["duration_s=0.5", "startup.identify_kinematics=false",
                                            "as_built.mode=none", "sensors.home_lengths=exact"])
    b = build(scn)
    law = b.law
    th = (0.02 * 2.16, 0.02 * 1.8)
    cls = Theorem1Fast if fast else Theorem1
    near = cls(law.robot, law.gains, law.effort, th, law.theta_m0, BOX_K, law.box_m,
               adapt=dataclasses.replace(law.adapt, identify=None))
    assert isinstance(b.law, Theorem1Fast)
    s = run_built(dataclasses.replace(b, law=near), tmp_path)
    return s, json.loads((tmp_path / "run.json").read_text())


@pytest.mark.filterwarnings("ignore:loadtxt")  # stopped in cycle 0: a log without rows
def test_near_singular_estimates_end_in_the_same_safe_stop_for_both_implementations(
        tmp_path: Path) -> None:
    s_fast, run_fast = _run_near_singular(tmp_path / "fast", True)
    s_slow, run_slow = _run_near_singular(tmp_path / "numpy", False)
    assert s_fast["faults"] == s_slow["faults"]
    (fault,) = s_fast["faults"]
    assert fault.startswith("t=0.000 s: ill-conditioned estimated Jacobian: cond(J^T) = 86.")
    assert "above the limit 50" in fault
    # the supervised stop ran (ramp to the holding pretension) and the drives were left safe
    assert run_fast["safe_stop_cycles"] == run_slow["safe_stop_cycles"] == 2


def test_condition_from_gram_equals_the_svd_ratio() -> None:
    from control.laws import condition_from_gram

    rng = np.random.default_rng(1)
    for _ in range(200):
        a = rng.normal(size=(2, 3)) * rng.uniform(0.01, 10.0)
        sv = np.linalg.svd(a, compute_uv=False)
        g = a @ a.T
        assert condition_from_gram(g[0, 0], g[0, 1], g[1, 1]) == pytest.approx(sv[0] / sv[1],
                                                                               rel=1e-9)
    assert math.isinf(condition_from_gram(1.0, 1.0, 1.0))  # rank 1
    assert math.isinf(condition_from_gram(math.nan, 0.0, 1.0))


@pytest.mark.parametrize("mode", ["freeze", "integrate"])
def test_both_implementations_adapt_identically_through_clips_holds_and_leakage(mode: str) -> None:
    """A sequence of steps with a low tension limit (some cycles clip), the hold after a
    clip and σ-leakage: the numpy and the scalar step stay equal."""
    eff = EffortConfig(2.0, 9.5, 0.9, 0.1, (2.0,) * 3, (9.5,) * 3)
    ad = AdaptConfig(on_saturation=mode, hold_after_clip_s=0.003, leakage_per_s=0.5,
                     max_condition=LIMIT)
    k0, m0 = (2.3, 1.7), (0.27,)
    args = (ROBOT, GAINS, eff, k0, m0, ((1.8, 1.5), (2.5, 2.1)), ((0.17,), (0.33,)))
    slow = Theorem1(*args, adapt=ad, theta_k_nom=(2.16, 1.8), theta_m_nom=(0.25,))
    fast = Theorem1Fast(*args, adapt=ad, theta_k_nom=(2.16, 1.8), theta_m_nom=(0.25,))
    rng = np.random.default_rng(7)
    x = (1.0, 0.8)
    q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
    ref0 = Reference((1.0, 0.8), (0.0, 0.0), (0.0, 0.0))
    st1 = slow.init_state(0.0, 1e-3, Measurement(0.0, x, q), ref0)
    st2 = fast.init_state(0.0, 1e-3, Measurement(0.0, x, q), ref0)
    clipped = held = 0
    for k in range(300):
        t = k * 1e-3
        ref = Reference((1.0 + rng.normal(0, 0.01), 0.8 + rng.normal(0, 0.01)),
                        tuple(rng.normal(0, 0.2, 2)), tuple(rng.normal(0, 3.0, 2)))
        meas = Measurement(t, x, q)
        c1, st1 = slow.update(t, 1e-3, meas, ref, st1)
        c2, st2 = fast.update(t, 1e-3, meas, ref, st2)
        np.testing.assert_allclose(c1.u, c2.u, atol=1e-9)
        np.testing.assert_allclose(st1.theta_k, st2.theta_k, atol=1e-12)
        np.testing.assert_allclose(st1.theta_m, st2.theta_m, atol=1e-12)
        assert st1.hold_until_s == st2.hold_until_s
        clipped += bool(c1.saturated or not c1.feasible)
        held += t < st1.hold_until_s
    assert 0 < clipped < 300  # both kinds of cycle occurred
    assert (held > 0) == (mode == "freeze")


def test_leakage_pulls_the_estimates_toward_the_nominal_values() -> None:
    """With s = 0 (at the reference, ν = 0) only the σ-modification acts:
    θ̂⁺ = θ̂ − dt σ (θ̂ − θ_nom)."""
    ad = AdaptConfig(leakage_per_s=2.0)
    args = (ROBOT, GAINS, EFFORT, (2.3, 1.7), (0.27,), ((1.8, 1.5), (2.5, 2.1)), ((0.17,), (0.33,)))
    for cls in (Theorem1, Theorem1Fast):
        law = cls(*args, adapt=ad, theta_k_nom=(2.16, 1.8), theta_m_nom=(0.25,))
        x = (1.0, 0.8)
        q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
        ref = Reference(x, (0.0, 0.0), (0.0, 0.0))
        st = law.init_state(0.0, 0.01, Measurement(0.0, x, q), ref)
        _, st = law.update(0.0, 0.01, Measurement(0.0, x, q), ref, st)
        np.testing.assert_allclose(st.theta_k, (2.3 - 0.02 * 0.14, 1.7 + 0.02 * 0.1), rtol=1e-12)
        np.testing.assert_allclose(st.theta_m, (0.27 - 0.02 * 0.02,), rtol=1e-12)
