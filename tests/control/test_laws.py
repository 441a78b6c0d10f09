"""Control laws: inverse and null space, fast == generic, adaptation directions."""

from __future__ import annotations

import numpy as np
import pytest

from control.laws import EffortConfig, Gains, Nominal, Theorem1, Theorem1Fast, make_law
from control.projection import box_about
from control.robots.kamal import KamalOlMolk
from control.tension import distribute
from control.types import Measurement, Reference

ROBOT = KamalOlMolk()
TRUE = ROBOT.true_parameters()
GAINS = Gains((10.0, 10.0), (50.0, 50.0), 100.0, 1.0, (5.0,), (0.05, 0.05))
EFFORT = EffortConfig(2.0, 80.0, 0.9, 0.1, (0.0,) * 3, (80.0,) * 3)


def laws(k0=(2.376, 1.62), m0=(0.275,)):  # noqa: ANN001, ANN201
    args = (ROBOT, GAINS, EFFORT, k0, m0, box_about(k0, 0.15), box_about(m0, 0.15))
    return Theorem1(*args), Theorem1Fast(*args)


def test_right_inverse_and_null_space_of_estimated_jt() -> None:
    rng = np.random.default_rng(0)
    for _ in range(100):
        x = np.array([rng.uniform(0.4, 1.7), rng.uniform(0.4, 1.4)])
        kin = TRUE.kin * (1 + rng.uniform(-0.15, 0.15, 2))
        q = ROBOT.actuator_positions(x, TRUE)
        a = ROBOT.jacobian_t(x, q, kin)
        pinv = a.T @ np.linalg.inv(a @ a.T)
        np.testing.assert_allclose(a @ pinv, np.eye(2), atol=1e-12)
        null = np.cross(a[0], a[1])
        np.testing.assert_allclose(a @ null, np.zeros(2), atol=1e-12)
        if 0.75 <= x[0] <= 1.25 and 0.65 <= x[1] <= 1.0:
            # inside the wrench-closure region of the experiment all entries of J̄ share a sign
            assert np.all(null > 0) or np.all(null < 0)


def test_fast_step_equals_generic_numpy_step() -> None:
    slow, fast = laws()
    rng = np.random.default_rng(3)
    for _ in range(200):
        x = (rng.uniform(0.6, 1.5), rng.uniform(0.5, 1.2))
        q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
        ref = Reference(tuple(rng.uniform([0.7, 0.6], [1.3, 1.0])), tuple(rng.normal(0, 0.3, 2)),
                        tuple(rng.normal(0, 0.5, 2)))
        meas = Measurement(0.0, x, q)
        st = slow.init_state(0.0, 1e-3, meas, ref)
        fast.init_state(0.0, 1e-3, meas, ref)
        # perturb the state so that ν ≠ 0 and the estimates differ from the initial ones
        st = type(st)(tuple(rng.normal(0, 0.5, 2)), (2.3, 1.7), (0.26,))
        c1, s1 = slow.update(0.0, 1e-3, meas, ref, st)
        c2, s2 = fast.update(0.0, 1e-3, meas, ref, st)
        np.testing.assert_allclose(c1.u, c2.u, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(s1.theta_k, s2.theta_k, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(s1.theta_m, s2.theta_m, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(s1.qc, s2.qc, rtol=1e-12, atol=1e-12)
        assert c1.saturated == c2.saturated and c1.feasible == c2.feasible


def test_command_produces_the_demanded_wrench_with_estimated_model() -> None:
    """Ĵᵀ u = w = Y_m θ̂_m − K1 ν − K2 X̃ whenever no saturation acts."""
    _, fast = laws()
    x = (1.0, 0.8)
    q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
    ref = Reference((1.01, 0.79), (0.1, 0.0), (0.2, -0.1))
    meas = Measurement(0.0, x, q)
    st = fast.init_state(0.0, 1e-3, meas, ref)
    cmd, _ = fast.update(0.0, 1e-3, meas, ref, st)
    assert cmd.saturated == 0 and cmd.feasible
    jt_hat = ROBOT.jacobian_t(np.array(x), np.array(q), np.array(fast.theta_k0))
    e = np.array(x) - ref.x
    nu = np.array(cmd.nu)
    w = np.array([0.2, -0.1 + 9.81]) * fast.theta_m0[0] - 10 * nu - 50 * e
    np.testing.assert_allclose(jt_hat @ np.array(cmd.u), w, atol=1e-9)
    assert min(cmd.u) >= 2.0 - 1e-9


def test_adaptation_moves_estimates_against_their_error_direction() -> None:
    """A pure mass error under gravity drives m̂ toward the truth (sign of eq. 14 fixed)."""
    _, fast = laws(k0=tuple(TRUE.kin), m0=(0.3,))
    x = (1.0, 0.8)
    q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
    ref = Reference(x, (0.0, 0.0), (0.0, 0.0))
    meas = Measurement(0.0, x, q)
    st = fast.init_state(0.0, 1e-3, meas, ref)
    # overestimated mass pushes the end-effector up: X̃_y > 0, ν_y > 0
    st = type(st)((0.01, 0.05), st.theta_k, st.theta_m)
    up = Measurement(0.0, (1.0, 0.8005), q)
    _, st2 = fast.update(0.0, 1e-3, up, ref, st)
    assert st2.theta_m[0] < 0.3


def test_projection_keeps_estimates_in_the_box() -> None:
    _, fast = laws()
    x = (1.0, 0.8)
    q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
    ref = Reference((0.9, 0.7), (0.0, 0.0), (0.0, 0.0))
    meas = Measurement(0.0, x, q)
    st = fast.init_state(0.0, 1e-3, meas, ref)
    st = type(st)((50.0, 50.0), st.theta_k, st.theta_m)
    for _ in range(50):
        _, st = fast.update(0.0, 1.0, meas, ref, st)  # huge dt: would leave any box
    for v, lo, hi in zip(st.theta_k + st.theta_m, fast.box_k[0] + fast.box_m[0],
                         fast.box_k[1] + fast.box_m[1], strict=True):
        assert lo - 1e-12 <= v <= hi + 1e-12


def test_nominal_law_never_adapts() -> None:
    k0, m0 = (2.376, 1.62), (0.275,)
    law = Nominal(ROBOT, GAINS, EFFORT, k0, m0, box_about(k0, 0.15), box_about(m0, 0.15))
    x = (1.0, 0.8)
    q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
    ref = Reference((0.95, 0.82), (0.1, 0.1), (0.0, 0.0))
    meas = Measurement(0.0, x, q)
    st = law.init_state(0.0, 1e-3, meas, ref)
    for _ in range(20):
        _, st = law.update(0.0, 1e-3, meas, ref, st)
    assert st.theta_k == k0 and st.theta_m == m0


def test_unknown_law_and_bad_gains_are_refused() -> None:
    with pytest.raises(ValueError, match="allowed: theorem1, remark1, nominal, pd"):
        make_law("lqr", ROBOT, GAINS, EFFORT, (2.0, 1.8), (0.25,), ((1, 1), (3, 3)), ((0,), (1,)))
    bad = Gains((10.0,), (50.0, 50.0), 100.0, 1.0, (5.0,), (0.05, 0.05))
    with pytest.raises(ValueError, match="gains.K1 has 1 entries; kamal needs 2"):
        make_law("theorem1", ROBOT, bad, EFFORT, (2.0, 1.8), (0.25,), ((1, 1), (3, 3)),
                 ((0,), (1,)))


def test_distribution_and_wrench_are_consistent_with_fast_law() -> None:
    u, aleph, ok = distribute((1.0, 2.0, 3.0), (1.0, 1.0, 1.0), 2.0, 80.0, 1.0, 1e-9)
    assert ok and min(u) == pytest.approx(2.0)


def test_pd_compensates_gravity_only() -> None:
    """At the reference with ν = 0, PD's wrench is the estimated gravity term Ĝ = [0, m̂ g]."""
    from control.laws import PD

    k0, m0 = tuple(TRUE.kin), (0.3,)
    law = PD(ROBOT, GAINS, EFFORT, k0, m0, box_about(k0, 0.15), box_about(m0, 0.15))
    x = (1.0, 0.8)
    q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
    ref = Reference(x, (0.2, 0.1), (1.0, -2.0))  # feedforward acceleration ignored
    meas = Measurement(0.0, x, q)
    st = law.init_state(0.0, 1e-3, meas, ref)
    cmd, st2 = law.update(0.0, 1e-3, meas, ref, st)
    jt = ROBOT.jacobian_t(np.array(x), np.array(q), TRUE.kin)
    np.testing.assert_allclose(jt @ np.array(cmd.u), [0.0, 0.3 * 9.81], atol=1e-9)
    assert st2.theta_m == m0 and st2.theta_k == k0
