"""Kamal-ol-molk model: Jacobian regressor, dynamics regressor, cable lengths."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from control.robots.kamal import KamalOlMolk, lengths_from_actuators

ROBOT = KamalOlMolk()
TRUE = ROBOT.true_parameters()
C, D = TRUE.kin


def geometric_jt(x: np.ndarray, c: float, d: float) -> np.ndarray:
    """Jᵀ straight from the cable routing: minus the unit vectors of each actuator's cables."""
    anchors = {1: (0.0, d), 3: (c, d), 5: (c, 0.0), 7: (0.0, 0.0)}

    def unit(k: int) -> np.ndarray:
        v = x - np.array(anchors[k])
        return v / np.linalg.norm(v)

    return -np.column_stack([unit(1) + 2 * unit(3), unit(1) + 2 * unit(7), 2 * unit(5)])


poses = st.tuples(st.floats(0.2, C - 0.2), st.floats(0.2, D - 0.2))


@settings(max_examples=200, deadline=None)
@given(poses)
def test_jt_regressor_equals_geometry(p: tuple[float, float]) -> None:
    x = np.array(p)
    q = ROBOT.actuator_positions(x, TRUE)
    y0, yk = ROBOT.jt_terms(x, q)
    jt = y0 + TRUE.kin[0] * yk[0] + TRUE.kin[1] * yk[1]
    np.testing.assert_allclose(jt, geometric_jt(x, C, D), rtol=0, atol=1e-12)


def test_jt_matches_paper_factorisation_35_36() -> None:
    """Jᵀ = −J_newᵀ L⁻¹ with (35) and L = diag{l2 l3, l2 l7, l5}."""
    x, y = 0.9, 0.7
    l1 = math.hypot(x, y - D)
    l3 = math.hypot(x - C, y - D)
    l5 = math.hypot(x - C, y)
    l7 = math.hypot(x, y)
    l2 = l1
    jnew = np.array([[l3 * x + 2 * l2 * (x - C), l7 * x + 2 * l2 * x, 2 * (x - C)],
                     [(l3 + 2 * l2) * (y - D), l7 * (y - D) + 2 * l2 * y, 2 * y]])
    big_l = np.diag([l2 * l3, l2 * l7, l5])
    q = ROBOT.actuator_positions(np.array([x, y]), TRUE)
    np.testing.assert_allclose(ROBOT.jacobian_t(np.array([x, y]), q, TRUE.kin),
                               -jnew @ np.linalg.inv(big_l), atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(poses)
def test_cable_lengths_recovered_from_actuator_lengths(p: tuple[float, float]) -> None:
    x = np.array(p)
    l_true = ROBOT.cable_lengths(x, TRUE)
    q = ROBOT.actuator_positions(x, TRUE)
    np.testing.assert_allclose(lengths_from_actuators(*q), l_true, rtol=0, atol=1e-12)


def test_cable_lengths_refuse_impossible_actuator_lengths() -> None:
    with pytest.raises(ValueError, match="fit no pose|non-positive"):
        lengths_from_actuators(0.1, 0.1, 10.0)


def test_dynamics_regressor_equals_dynamics() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        xi1 = rng.normal(size=2)
        ym = ROBOT.dyn_regressor(np.array([1.0, 0.8]), rng.normal(size=2), xi1, rng.normal(size=2))
        m = TRUE.dyn[0]
        expected = m * xi1 + np.array([0.0, m * 9.81])  # M ξ1 + C ξ2 + G with C = 0
        np.testing.assert_allclose(ym @ TRUE.dyn, expected, atol=1e-13)


def test_forward_dynamics_is_newton() -> None:
    x = np.array([1.2, 0.6])
    u = np.array([10.0, 20.0, 5.0])
    acc = ROBOT.forward_dynamics(x, np.zeros(2), u, TRUE)
    expected = geometric_jt(x, C, D) @ u / TRUE.dyn[0] - np.array([0.0, 9.81])
    np.testing.assert_allclose(acc, expected, atol=1e-12)


def test_bad_construction_values_are_refused() -> None:
    with pytest.raises(ValueError, match="mass_kg"):
        KamalOlMolk(mass_kg=-1.0)
