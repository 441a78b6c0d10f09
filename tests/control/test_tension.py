"""Remark 4 tension distribution and the final saturation."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from control.robots.kamal import KamalOlMolk
from control.tension import distribute, saturate

ROBOT = KamalOlMolk()
TRUE = ROBOT.true_parameters()


@settings(max_examples=300, deadline=None)
@given(st.floats(0.4, 1.7), st.floats(0.4, 1.4), st.floats(-20, 20), st.floats(-10, 30),
       st.floats(0.01, 0.99))
def test_feasible_wrench_is_produced_exactly_within_bounds(x: float, y: float, fx: float,
                                                           fy: float, mu1: float) -> None:
    pos = np.array([x, y])
    a = ROBOT.jacobian_t(pos, ROBOT.actuator_positions(pos, TRUE), TRUE.kin)
    w = np.array([fx, fy])
    u0 = a.T @ np.linalg.solve(a @ a.T, w)
    null = np.cross(a[0], a[1])
    u, aleph, feasible = distribute(list(u0), list(null), 1.0, 80.0, mu1, 1 - mu1)
    u = np.array(u)
    np.testing.assert_allclose(a @ u, w, atol=1e-9)  # the null space adds no wrench
    if feasible:
        assert np.all(u >= 1.0 - 1e-9) and np.all(u <= 80.0 + 1e-9)
    else:
        # only reported infeasible when no ℵ exists: check by brute force
        n = null / np.sum(null)
        lo = max((1.0 - u0[i]) / n[i] for i in range(3))
        hi = min((80.0 - u0[i]) / n[i] for i in range(3))
        assert lo > hi


def test_mu_weights_select_the_tension_level() -> None:
    u0, null = [0.0, 0.0, 0.0], [1.0, 2.0, 1.0]
    low, _, _ = distribute(u0, null, 2.0, 80.0, 1.0, 1e-12)
    high, _, _ = distribute(u0, null, 2.0, 80.0, 1e-12, 1.0)
    mid, _, _ = distribute(u0, null, 2.0, 80.0, 0.5, 0.5)
    assert min(low) == np.float64(2.0) or math.isclose(min(low), 2.0)
    assert math.isclose(max(high), 80.0)
    assert min(low) < min(mid) < min(high)


def test_orientation_of_null_vector_does_not_matter() -> None:
    u0 = [5.0, -3.0, 10.0]
    a, _, ok1 = distribute(u0, [1.0, 2.0, 0.5], 2.0, 80.0, 0.7, 0.3)
    b, _, ok2 = distribute(u0, [-1.0, -2.0, -0.5], 2.0, 80.0, 0.7, 0.3)
    np.testing.assert_allclose(a, b, atol=1e-12)
    assert ok1 and ok2


def test_infeasible_wrench_is_reported_and_keeps_cables_taut() -> None:
    u, _, feasible = distribute([100.0, -50.0, 0.0], [1.0, 1.0, 1.0], 2.0, 80.0, 0.5, 0.5)
    assert not feasible
    assert min(u) >= 2.0 - 1e-12  # the low bound wins; saturation then clips the top


def test_saturation_counts_and_catches_nan() -> None:
    u, n = saturate([-1.0, 50.0, 90.0, float("nan")], [0.0] * 4, [80.0] * 4)
    assert u == [0.0, 50.0, 80.0, 0.0] and n == 3


def test_distribute3_is_distribute_bit_for_bit() -> None:
    """The unrolled three-actuator distribution of the 1 kHz step gives the same bits,
    feasible or not, for either orientation of the null vector and a near-zero entry."""
    from control.tension import distribute, distribute3

    rng = np.random.default_rng(11)
    cases = [([5.0, -3.0, 8.0], [1.0, 2.0, 0.5]), ([5.0, 9.0, 8.0], [-1.0, -2.0, -0.5]),
             ([5.0, 90.0, 8.0], [1.0, 1e-13, 0.5]), ([200.0, -300.0, 8.0], [1.0, -2.0, 0.5])]
    cases += [(list(rng.normal(10, 20, 3)), list(rng.normal(0, 1, 3))) for _ in range(2000)]
    seen = set()
    for u0, null in cases:
        u, _, feas = distribute(u0, null, 2.0, 80.0, 10.0, 1.0)
        got = distribute3(*u0, *null, 2.0, 80.0, 10.0, 1.0)
        assert list(got[:3]) == u and got[3] == feas
        seen.add(feas)
    assert seen == {True, False}
