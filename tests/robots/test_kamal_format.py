"""The Kamal-ol-molk expressed in the description format (paradapt/robots/kamal_ol_molk.yaml)
gives the hand-written model (control/robots/kamal.py) to 1e-12.

One difference is by design: from three encoders the hand-written model recovers the
eight cable lengths with its rectangle's British-flag identity, which a generic
description does not know; a described robot with grouped cables takes them from the
measured pose and the nominal anchors. So Jᵀ's regressor is compared at the same
(measured) cable lengths."""

from __future__ import annotations

import numpy as np

from control.robots.kamal import KamalOlMolk, lengths_from_actuators
from paradapt.robotfile import load_robot
from tests.robots.conftest import EXAMPLES

HAND = KamalOlMolk()
GEN = load_robot(EXAMPLES / "kamal_ol_molk.yaml")


def poses(k: int = 200) -> np.ndarray:
    rng = np.random.default_rng(11)
    return rng.uniform([0.2, 0.2], [1.96, 1.6], size=(k, 2))


def test_same_names_sizes_parameters() -> None:
    assert (GEN.n, GEN.m) == (HAND.n, HAND.m) == (2, 3)
    assert GEN.kin_names == HAND.kin_names and GEN.dyn_names == HAND.dyn_names
    np.testing.assert_array_equal(GEN.nominal_parameters().kin, HAND.nominal_parameters().kin)
    np.testing.assert_array_equal(GEN.nominal_parameters().dyn, HAND.nominal_parameters().dyn)
    np.testing.assert_array_equal(GEN.effort_max, HAND.effort_max)


def test_inverse_kinematics_equal() -> None:
    p = HAND.true_parameters()
    for x in poses():
        np.testing.assert_allclose(GEN.actuator_positions(x, p), HAND.actuator_positions(x, p),
                                   rtol=0, atol=1e-12)


def test_jt_regressor_equal_at_the_measured_lengths() -> None:
    p = HAND.true_parameters()
    for x in poses():
        q = HAND.actuator_positions(x, p)
        l1, l3, l5, l7 = lengths_from_actuators(*q)
        y0, yk = GEN.jt_terms_from_lengths(x, np.array([l1, l1, l3, l3, l5, l5, l7, l7]))
        h0, hk = HAND.jt_terms(x, q)
        np.testing.assert_allclose(y0, h0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(yk, hk, rtol=0, atol=1e-12)


def test_dynamics_and_regressor_equal() -> None:
    p = HAND.true_parameters()
    rng = np.random.default_rng(12)
    for x in poses(100):
        v, a1, a2 = rng.normal(size=(3, 2))
        u = rng.uniform(0, 80, 3)
        np.testing.assert_allclose(GEN.forward_dynamics(x, v, u, p),
                                   HAND.forward_dynamics(x, v, u, p), rtol=0, atol=1e-12)
        np.testing.assert_allclose(GEN.dyn_regressor(x, v, a1, a2),
                                   HAND.dyn_regressor(x, v, a1, a2), rtol=0, atol=1e-12)
