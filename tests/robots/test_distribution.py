"""Tension distribution for any redundancy (control/distribution.py), property-based over
random geometries and wrenches, with scipy's LP as the independent feasibility oracle:
exact on feasible wrenches, every cable in its limits whenever a feasible set exists,
infeasible reported otherwise; and the law uses it for m − n = 2."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from control.distribution import closed_form, distribute_wrench, feasible_lp, pott_improved
from control.tension import distribute


@st.composite
def problems(draw):  # noqa: ANN001, ANN201
    n = draw(st.sampled_from([2, 3, 6]))
    r = draw(st.sampled_from([1, 2, 3]))
    m = n + r
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, m))
    # half the cases: a wrench inside the feasible set (A u for u in the box), the other
    # half: a random wrench that may or may not be feasible
    lo = np.full(m, draw(st.floats(0.0, 5.0)))
    hi = lo + draw(st.floats(1.0, 100.0))
    if draw(st.booleans()):
        w = a @ rng.uniform(lo, hi)
    else:
        w = rng.normal(size=n) * draw(st.floats(0.1, 300.0))
    level = draw(st.floats(0.0, 1.0))
    return a, w, lo, hi, level


@settings(max_examples=200, deadline=None)
@given(problems())
def test_distribution_is_exact_in_limits_or_reports_infeasible(p) -> None:  # noqa: ANN001
    a, w, lo, hi, level = p
    u, ok = distribute_wrench(a, w, lo, hi, level)
    truth = feasible_lp(a, w, lo, hi)
    assert ok == truth
    assert np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9)  # clipped even when infeasible
    if ok:
        np.testing.assert_allclose(a @ u, w, atol=1e-7 * max(1.0, float(np.abs(w).max())))


@settings(max_examples=60, deadline=None)
@given(problems())
def test_distribution_is_the_optimum_nearest_the_preferred_level(p) -> None:  # noqa: ANN001
    """Compared with scipy's constrained least squares (SLSQP) on the same QP."""
    from scipy.optimize import minimize

    a, w, lo, hi, level = p
    u, ok = distribute_wrench(a, w, lo, hi, level)
    if not ok:
        return
    up = lo + level * (hi - lo)
    res = minimize(lambda v: float((v - up) @ (v - up)), np.clip(closed_form(a, w, up), lo, hi),
                   jac=lambda v: 2 * (v - up), method="SLSQP",
                   constraints=[{"type": "eq", "fun": lambda v: a @ v - w, "jac": lambda v: a}],
                   bounds=list(zip(lo, hi, strict=True)), options={"ftol": 1e-12, "maxiter": 500})
    if res.success and np.allclose(a @ res.x, w, atol=1e-6):
        assert float((u - up) @ (u - up)) <= float((res.x - up) @ (res.x - up)) + 1e-6 * (
            1 + float((res.x - up) @ (res.x - up)))


def test_redundancy_one_agrees_with_remark_4_feasibility() -> None:
    """For m = n + 1 the new distribution and Remark 4's agree on feasibility."""
    rng = np.random.default_rng(2)
    for _ in range(300):
        a = rng.normal(size=(2, 3))
        w = rng.normal(size=2) * 30
        u0 = np.linalg.pinv(a) @ w
        null = np.linalg.svd(a)[2][-1]
        _, _, ok4 = distribute(list(u0), list(null), 2.0, 80.0, 0.9, 0.1)
        _, ok = distribute_wrench(a, w, np.full(3, 2.0), np.full(3, 80.0), 0.1)
        assert ok == ok4


def test_pott_improved_in_limits_when_it_says_feasible() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.normal(size=(6, 8))
        w = a @ rng.uniform(5, 100, 8)
        u, ok = pott_improved(a, w, np.full(8, 5.0), np.full(8, 100.0))
        if ok:
            np.testing.assert_allclose(a @ u, w, atol=1e-8)
            assert np.all(u >= 5 - 1e-9) and np.all(u <= 100 + 1e-9)


def test_law_distributes_for_two_redundant_cables() -> None:
    """Theorem 1 on the 8-cable spatial example: Ĵᵀ u = w exactly, tensions in limits."""
    from control.types import Measurement, Reference
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario
    from tests.robots.conftest import SPATIAL8

    b = build(load_scenario(robot=str(SPATIAL8), overrides=["duration_s=1"]))
    law = b.law
    x = b.x_home + 0.002
    q = b.robot.actuator_positions(x, b.true)
    meas = Measurement(0.0, tuple(x), tuple(q))
    ref = Reference(*(np.asarray(v[0]) for v in b.ref))
    st0 = law.init_state(0.0, b.period_s, meas, ref)
    cmd, _ = law.update(0.0, b.period_s, meas, ref, st0)
    assert cmd.feasible
    u = np.asarray(cmd.u)
    assert np.all(u >= law.effort.u_min - 1e-9) and np.all(u <= law.effort.u_max + 1e-9)
    jt = b.robot.jacobian_t(x, q, np.asarray(law.theta_k0))
    nu = np.asarray(cmd.nu)
    g = law.gains
    ym = b.robot.dyn_regressor(x, ref.xd, ref.xdd, ref.xd)
    w = ym @ np.asarray(law.theta_m0) - np.asarray(g.K1) * nu - np.asarray(g.K2) * (x - ref.x)
    np.testing.assert_allclose(jt @ u, w, atol=1e-9)
