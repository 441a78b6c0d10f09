"""Derived models of described cable robots, checked at random poses: Jᵀ against the
finite-difference Jacobian of the inverse kinematics, the regressor against the dynamics,
M = Mᵀ > 0, energy conserved in free motion, the orientation helpers."""

from __future__ import annotations

import numpy as np
import pytest

from control.robots.described import (
    expm_so3,
    left_jacobian,
    left_jacobian_and_dot,
    left_jacobian_dot,
    rotation_and_jacobians,
)
from paradapt.robotfile import load_robot
from tests.robots.conftest import EXAMPLES, asymmetric

ROBOTS = {"planar4": load_robot(EXAMPLES / "planar4.yaml"),
          "spatial8": load_robot(EXAMPLES / "spatial8.yaml"),
          "planar4-offset": asymmetric("xyth"), "spatial8-asym": asymmetric("xyz")}


def random_pose(robot, rng: np.random.Generator) -> np.ndarray:  # noqa: ANN001
    lo, hi = (np.asarray(v) for v in robot.sample_box)
    return lo + (hi - lo) * rng.uniform(0.1, 0.9, robot.n)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_jt_regressor_from_measured_lengths_equals_finite_differences(name: str) -> None:
    robot = ROBOTS[name]
    true = robot.true_parameters()
    rng = np.random.default_rng(3)
    for _ in range(30):
        x = random_pose(robot, rng)
        q = robot.actuator_positions(x, true)
        jt = robot.jacobian_t(x, q, true.kin)
        fd = np.zeros_like(jt)
        for i in range(robot.n):
            e = np.zeros(robot.n)
            e[i] = 1e-6
            fd[i] = -(robot.actuator_positions(x + e, true) - robot.actuator_positions(x - e, true)) / 2e-6
        np.testing.assert_allclose(jt, fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_jt_is_affine_in_the_anchor_parameters(name: str) -> None:
    """Y0 + Σ θ_k Y_k at *other* anchors equals the geometric Jᵀ those anchors give
    with the same (measured) lengths: the parameters enter linearly."""
    robot = ROBOTS[name]
    true = robot.true_parameters()
    rng = np.random.default_rng(4)
    x = random_pose(robot, rng)
    lengths = robot.cable_lengths(x, true)
    y0, yk = robot.jt_terms_from_lengths(x, lengths)
    for _ in range(5):
        kin = true.kin + rng.normal(scale=0.05, size=len(true.kin))
        v, r = robot.cable_vectors(x, kin)
        s = v / lengths[:, None]
        if robot.kind == "xyth":
            cols = np.vstack([s.T, r[:, 0] * s[:, 1] - r[:, 1] * s[:, 0]])
        else:
            cols = np.vstack([s.T, left_jacobian(x[3:]).T @ np.cross(r, s).T])
        np.testing.assert_allclose(y0 + np.tensordot(kin, yk, axes=1), cols, atol=1e-12)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_regressor_equals_the_dynamics_and_mass_matrix_is_spd(name: str) -> None:
    robot = ROBOTS[name]
    dyn = robot.true_parameters().dyn
    rng = np.random.default_rng(5)
    for _ in range(30):
        x = random_pose(robot, rng)
        xd = rng.normal(size=robot.n)
        xdd = rng.normal(size=robot.n)
        m = robot.mass_matrix(x, dyn)
        np.testing.assert_allclose(m, m.T, atol=1e-14)
        assert np.min(np.linalg.eigvalsh(m)) > 0
        # M from the regressor's acceleration slot equals the closed-form M
        zero = np.zeros(robot.n)
        g = robot.dyn_regressor(x, zero, zero, zero) @ dyn
        cols = [robot.dyn_regressor(x, zero, e, zero) @ dyn - g for e in np.eye(robot.n)]
        np.testing.assert_allclose(np.column_stack(cols), m, atol=1e-12)
        # Y_m θ_m = M ẍ + C ẋ + G: the acceleration the plant computes back from it
        tau = robot.dyn_regressor(x, xd, xdd, xd) @ dyn
        u_free = np.zeros(robot.m)
        acc = np.linalg.solve(m, tau - robot.dyn_regressor(x, xd, zero, xd) @ dyn)
        np.testing.assert_allclose(acc, xdd, atol=1e-10)
        a_plant = robot.forward_dynamics(x, xd, u_free, robot.true_parameters(), w_ext=tau)
        np.testing.assert_allclose(a_plant, xdd, atol=1e-9)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_energy_is_conserved_in_free_motion(name: str) -> None:
    """No cable tension, gravity on: RK4 at 0.1 ms conserves kinetic + potential energy
    (a wrong Coriolis or Ṫ term shows as drift at once)."""
    robot = ROBOTS[name]
    true = robot.true_parameters()
    rng = np.random.default_rng(6)
    x = robot.home.copy()
    v = rng.normal(size=robot.n) * np.r_[[0.3] * (2 if robot.n < 6 else 3),
                                         [2.0] * (robot.n - (2 if robot.n < 6 else 3))]
    u = np.zeros(robot.m)
    e0 = robot.energy(x, v, true)
    h = 1e-4

    def f(xx: np.ndarray, vv: np.ndarray) -> np.ndarray:
        return robot.forward_dynamics(xx, vv, u, true)

    for _ in range(3000):
        a1 = f(x, v)
        v1 = v + 0.5 * h * a1
        a2 = f(x + 0.5 * h * v, v1)
        v2 = v + 0.5 * h * a2
        a3 = f(x + 0.5 * h * v1, v2)
        v3 = v + h * a3
        a4 = f(x + h * v2, v3)
        x = x + h / 6 * (v + 2 * v1 + 2 * v2 + v3)
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    ke = 0.5 * float(v @ robot.mass_matrix(x, true.dyn) @ v)
    assert ke > 0.01  # it moved
    assert abs(robot.energy(x, v, true) - e0) < 1e-8 * max(1.0, abs(e0))


def test_left_jacobian_maps_rates_to_angular_velocity() -> None:
    rng = np.random.default_rng(7)
    r0 = expm_so3(np.array([0.3, -0.2, 0.5]))
    for phi in [np.zeros(3), np.array([1e-5, 0.0, 2e-5]), rng.normal(size=3) * 0.6]:
        v = rng.normal(size=3)
        h = 1e-6
        rp = expm_so3(phi + h * v) @ r0
        rm = expm_so3(phi - h * v) @ r0
        rdot = (rp - rm) / (2 * h)
        w = rdot @ (expm_so3(phi) @ r0).T
        omega = np.array([w[2, 1], w[0, 2], w[1, 0]])
        np.testing.assert_allclose(left_jacobian(phi) @ v, omega, atol=1e-8)
        tdot = (left_jacobian(phi + h * v) - left_jacobian(phi - h * v)) / (2 * h)
        np.testing.assert_allclose(left_jacobian_dot(phi, v), tdot, atol=1e-7)


def test_rotation_stays_orthonormal() -> None:
    """The plant integrates φ: R = exp([φ]×) R₀ is a rotation for any φ (no drift)."""
    rng = np.random.default_rng(8)
    for _ in range(20):
        r = expm_so3(rng.normal(size=3))
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
        assert abs(np.linalg.det(r) - 1) < 1e-14


def test_scalar_rotation_kernel_equals_the_numpy_helpers() -> None:
    rng = np.random.default_rng(9)
    r0 = expm_so3(np.array([0.2, -0.1, 0.3]))
    for phi in [np.zeros(3), np.array([1e-7, 0.0, 2e-7]), *(rng.normal(size=(20, 3)) * 0.8)]:
        v = rng.normal(size=3)
        rot, t, td = rotation_and_jacobians(phi, v, r0)
        t2, td2 = left_jacobian_and_dot(phi, v)
        np.testing.assert_allclose(rot, expm_so3(phi) @ r0, atol=1e-15)
        np.testing.assert_allclose(t, t2, atol=1e-15)
        np.testing.assert_allclose(td, td2, atol=1e-14)
        np.testing.assert_allclose(td, left_jacobian_dot(phi, v), atol=1e-14)
