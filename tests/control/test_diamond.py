"""ARAS-Diamond model: kinematics, Jacobian regressor, dynamics, regressor, refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from control.robots import get_robot
from control.robots.base import ParameterSet
from control.robots.diamond import (
    DYN_NAMES,
    PAPER_GAINS_REMARK1,
    PERTURBATION_DYN,
    PERTURBATION_KIN,
    TRAJECTORY_48,
    ArasDiamond,
    _Kin,
    inverse_dynamics,
    rigid_parameters,
)

MASSES = (0.1170118419, 0.1121923268, 0.1555782254, 0.1453301931)


@pytest.fixture(scope="module")
def robot() -> ArasDiamond:
    return ArasDiamond()


@pytest.fixture(scope="module")
def true_p(robot: ArasDiamond) -> ParameterSet:
    return robot.true_parameters()


def no_friction(p: ParameterSet) -> ParameterSet:
    return ParameterSet(kin=p.kin, dyn=np.concatenate((p.dyn[:36], [0.0, 0.0])))


def workspace_samples(n: int, seed: int) -> np.ndarray:
    """Poses spread over the whole workspace 0 < γ < π/2 (kept 0.05 rad off its edges)."""
    rng = np.random.default_rng(seed)
    return np.column_stack((rng.uniform(-math.pi, math.pi, n), rng.uniform(0.05, 1.52, n)))


def trajectory_48(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    off = np.array(TRAJECTORY_48["offset_rad"])
    amp = np.array(TRAJECTORY_48["amplitude_rad"])
    w = np.array(TRAJECTORY_48["omega_rad_s"])
    return off + amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w**2 * np.sin(w * t)


# --------------------------------------------------------------------------- contract


def test_registry_builds_the_model_with_the_contract_attributes() -> None:
    robot = get_robot("diamond")
    assert isinstance(robot, ArasDiamond)
    assert (robot.name, robot.n, robot.m) == ("diamond", 2, 2)
    assert robot.task_axes == ("phi", "gamma")
    assert (robot.task_unit, robot.actuator_kind) == ("rad", "revolute")
    assert robot.kin_names == ("cot_alpha",)
    assert len(robot.dyn_names) == 38 == len(set(robot.dyn_names))
    assert robot.dyn_names[:9] == (
        "m1rho1_x", "m1rho1_y", "m1rho1_z",
        "I1_xx", "I1_xy", "I1_xz", "I1_yy", "I1_yz", "I1_zz",
    )  # fmt: skip
    assert robot.dyn_names[-2:] == ("fv_phi", "fv_gamma")
    np.testing.assert_array_equal(robot.effort_max, [2.0, 2.0])
    np.testing.assert_array_equal(robot.effort_min, [-2.0, -2.0])
    for p in (robot.nominal_parameters(), robot.true_parameters()):
        assert p.kin.shape == (1,) and p.dyn.shape == (38,)
        np.testing.assert_allclose(p.kin, [1.0])
        np.testing.assert_array_equal(p.dyn[36:], [0.034, 0.008])


def test_paper_constants() -> None:
    assert PAPER_GAINS_REMARK1 == {"K": 4.0, "Pi": 8.0, "Gamma": 1.0, "gamma_k": 3.0}
    assert (PERTURBATION_KIN, PERTURBATION_DYN) == (0.10, 0.20)
    np.testing.assert_allclose(TRAJECTORY_48["offset_rad"], [math.pi / 2, math.pi / 3])
    np.testing.assert_allclose(TRAJECTORY_48["amplitude_rad"], [math.pi / 9, math.pi / 9])


def test_published_set_from_masses_offsets_and_com_inertias() -> None:
    p = rigid_parameters("published").reshape(4, 9)
    # link 1: h = m L [sin t, 0, cos t]; Izz about the RCM = Izz_c + m L² sin² t
    m1, ell, t = MASSES[0], 0.252, math.radians(22.9518)
    np.testing.assert_allclose(p[0, :3], m1 * ell * np.array([math.sin(t), 0.0, math.cos(t)]))
    np.testing.assert_allclose(p[0, 8], 1.7161749378e-5 + m1 * (ell * math.sin(t)) ** 2)
    np.testing.assert_allclose(p[0, 3], 6.4413629155e-4 + m1 * (ell * math.cos(t)) ** 2)
    np.testing.assert_allclose(p[0, 5], -m1 * ell**2 * math.sin(t) * math.cos(t))  # Ixz
    np.testing.assert_allclose(p[:, [1, 4, 7]], 0.0, atol=1e-20)  # y-symmetric links


def test_table2_set_corrects_the_izz_typo() -> None:
    p = rigid_parameters("table2").reshape(4, 9)
    np.testing.assert_allclose(p[:, :3], [[0.011, 0, 0.027], [0.009, 0, 0.023],
                                          [0.016, 0, 0.039], [0.011, 0, 0.027]])  # fmt: skip
    # CoM Izz 1.716e-5 (printed 1.716e-4) and 2.348e-5 (printed 2.348e-4) + h_x²/m
    np.testing.assert_allclose(p[0, 8], 1.716e-5 + 0.011**2 / MASSES[0])
    np.testing.assert_allclose(p[3, 8], 2.348e-5 + 0.011**2 / MASSES[3])
    # Table II truncates the first moments (0.0098 -> 0.009): within 20 % of the published set
    pub = rigid_parameters("published").reshape(4, 9)
    np.testing.assert_allclose(p[:, [0, 2, 3, 6, 8]], pub[:, [0, 2, 3, 6, 8]], rtol=0.2)
    with pytest.raises(ValueError, match="unknown ARAS-Diamond parameter set 'paper'"):
        rigid_parameters("paper")


# --------------------------------------------------------------------------- kinematics


def test_inverse_kinematics_closes_the_loop_and_forward_kinematics_inverts_it(
    robot: ArasDiamond, true_p: ParameterSet
) -> None:
    al = be = math.pi / 4
    for x in workspace_samples(50, seed=1):
        q = robot.actuator_positions(x, true_p)
        d = np.array([math.sin(x[1]) * math.cos(x[0]), math.sin(x[1]) * math.sin(x[0]),
                      math.cos(x[1])])  # fmt: skip
        for th in q:
            u = np.array([math.sin(al) * math.cos(th), math.sin(al) * math.sin(th), math.cos(al)])
            assert u @ d == pytest.approx(math.cos(be), abs=1e-13)
        assert q[0] > q[1]  # A > 0 branch
        np.testing.assert_allclose(robot.forward_kinematics(q), x, atol=1e-9)


def test_jt_terms_equal_the_finite_difference_jacobian_of_the_inverse_kinematics(
    robot: ArasDiamond, true_p: ParameterSet
) -> None:
    h = 1e-6
    for x in workspace_samples(40, seed=2):
        q = robot.actuator_positions(x, true_p)
        cols = [
            (robot.actuator_positions(x + h * e, true_p) - robot.actuator_positions(x - h * e, true_p))
            / (2 * h)
            for e in np.eye(2)
        ]
        jac_fd = np.column_stack(cols)  # ∂q/∂x
        y0, yk = robot.jt_terms(x, q)
        assert y0.shape == (2, 2) and yk.shape == (1, 2, 2)
        np.testing.assert_allclose(robot.jacobian_t(x, q, true_p.kin), jac_fd.T, atol=1e-7)
        # the paper's printed (44) has the opposite sign in its second row
        a_hat = 0.5 * (q[0] - q[1])
        xi = (1.0 - math.cos(a_hat) / math.tan(x[1])) / math.sin(a_hat)
        np.testing.assert_allclose(jac_fd.T[1], [-xi, xi], atol=1e-7)


def test_jt_terms_are_affine_in_cot_alpha_with_measured_q(robot: ArasDiamond) -> None:
    x, q = np.array([0.4, 0.9]), np.array([1.3, -0.2])  # q need not match x: it is measured
    a_hat = 0.75
    y0, yk = robot.jt_terms(x, q)
    k = math.cos(a_hat) / math.tan(0.9) / math.sin(a_hat)
    np.testing.assert_allclose(y0, [[1, 1], [k, -k]])
    np.testing.assert_allclose(yk[0], [[0, 0], [-1 / math.sin(a_hat), 1 / math.sin(a_hat)]])


def test_angular_velocity_jacobians_match_the_rotating_link_frames() -> None:
    """Ṙ_i R_iᵀ = (J_ωi ẋ)× and dJ_ωi/dt by finite differences along a motion."""
    h = 1e-6
    rng = np.random.default_rng(3)
    for x in workspace_samples(10, seed=3):
        v = rng.normal(size=2)
        k, kp, km = (
            _Kin(x, math.pi / 4, v),
            _Kin(x + h * v, math.pi / 4, None),
            _Kin(x - h * v, math.pi / 4, None),
        )
        for i in range(4):
            np.testing.assert_allclose(k.rot[i] @ k.rot[i].T, np.eye(3), atol=1e-14)
            w_skew = (kp.rot[i] - km.rot[i]) / (2 * h) @ k.rot[i].T
            w = np.array([w_skew[2, 1], w_skew[0, 2], w_skew[1, 0]])
            np.testing.assert_allclose(w_skew + w_skew.T, 0.0, atol=1e-7)
            np.testing.assert_allclose(w, k.jw[i] @ v, atol=1e-7)
            np.testing.assert_allclose((kp.jw[i] - km.jw[i]) / (2 * h), k.jw_dot[i], atol=1e-6)
        np.testing.assert_array_equal(k.jw_dot_given(), k.jw_dot)
        with pytest.raises(ValueError, match="without xdot"):
            kp.jw_dot_given()


# --------------------------------------------------------------------------- dynamics


@pytest.mark.parametrize("name", ["published", "table2"])
def test_mass_matrix_symmetric_positive_definite_over_the_workspace(robot: ArasDiamond, name: str) -> None:
    for x in workspace_samples(300, seed=4):
        mass = robot.mass_matrix(x, name)
        np.testing.assert_array_equal(mass, mass.T)
        assert np.linalg.eigvalsh(mass)[0] > 1e-3  # kg·m²; the sampled minimum is ≈ 7e-3


def test_mdot_minus_2c_is_skew_symmetric(robot: ArasDiamond, true_p: ParameterSet) -> None:
    h = 1e-6
    rng = np.random.default_rng(5)
    for x in workspace_samples(40, seed=5):
        v = rng.normal(size=2)
        mdot = (robot.mass_matrix(x + h * v, true_p) - robot.mass_matrix(x - h * v, true_p)) / (2 * h)
        c = robot.coriolis_matrix(x, v, true_p)
        s = mdot - 2 * c
        scale = max(np.abs(c).max(), np.abs(mdot).max())
        assert np.abs(s + s.T).max() < 1e-6 * scale
        # and C is not trivially symmetric-free: Ṁ − 2C is not zero
        assert np.abs(s).max() > 1e-3 * scale


def test_gravity_is_the_gradient_of_the_potential(robot: ArasDiamond, true_p: ParameterSet) -> None:
    h = 1e-6
    for x in workspace_samples(20, seed=6):
        grad = [
            (robot.potential_energy(x + h * e, true_p) - robot.potential_energy(x - h * e, true_p)) / (2 * h)
            for e in np.eye(2)
        ]
        np.testing.assert_allclose(robot.gravity_vector(x, true_p), grad, atol=1e-8)


def _free_motion_energy(robot: ArasDiamond, y0: np.ndarray, t_end: float) -> np.ndarray:
    p = no_friction(robot.true_parameters())

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate((y[2:], robot.forward_dynamics(y[:2], y[2:], np.zeros(2), p)))

    sol = solve_ivp(rhs, (0.0, t_end), y0, method="DOP853", rtol=1e-12, atol=1e-12,
                    t_eval=np.linspace(0.0, t_end, 51))  # fmt: skip
    assert sol.success
    return np.array(
        [[robot.kinetic_energy(y[:2], y[2:], p), robot.potential_energy(y[:2], p)] for y in sol.y.T]
    )


def test_energy_is_conserved_over_1s_of_free_motion() -> None:
    """Zero torque, no friction: T + U constant to 1e-6 relative while T changes 400-fold.

    g is reduced to 1 m/s²: at 9.81 m/s² the robot has no equilibrium inside its
    workspace and every free motion reaches the folded pose γ = π/2 well within 1 s.
    """
    robot = ArasDiamond(gravity=[0.0, -1.0, 0.0])
    e = _free_motion_energy(robot, np.array([0.776, 1.021, 0.678, 0.835]), 1.0)
    total = e.sum(axis=1)
    assert np.ptp(total) < 1e-6 * np.abs(total).max()
    assert e[:, 0].max() > 100 * e[:, 0].min()  # energy really moves between T and U


def test_energy_is_conserved_in_free_motion_at_full_gravity_and_without_gravity() -> None:
    e = _free_motion_energy(ArasDiamond(), np.array([0.776, 1.021, 0.678, 0.835]), 0.15)
    total = e.sum(axis=1)
    assert np.ptp(total) < 1e-6 * np.abs(total).max()
    assert np.ptp(e[:, 0]) > 0.5 * e[:, 0].max()
    e = _free_motion_energy(ArasDiamond(gravity=[0, 0, 0]), np.array([-1.18, 0.74, 1.97, -0.18]), 1.0)
    np.testing.assert_array_equal(e[:, 1], 0.0)
    assert np.ptp(e[:, 0]) < 1e-6 * e[0, 0]


def test_regressor_times_parameters_equals_the_dynamics(robot: ArasDiamond, true_p: ParameterSet) -> None:
    rng = np.random.default_rng(7)
    nominal = robot.nominal_parameters()
    for x in workspace_samples(50, seed=7):
        v, xi1, xi2 = rng.normal(size=(3, 2))
        y = robot.dyn_regressor(x, v, xi1, xi2)
        assert y.shape == (2, 38)
        for p in (true_p, nominal):
            lhs = (
                robot.mass_matrix(x, p) @ xi1
                + robot.coriolis_matrix(x, v, p) @ xi2
                + robot.gravity_vector(x, p)
                + p.dyn[36:] * v
            )
            np.testing.assert_allclose(y @ p.dyn, lhs, rtol=0, atol=1e-10)


def test_scalar_regressor_matches_the_numpy_link_frame_path(robot: ArasDiamond) -> None:
    rng = np.random.default_rng(13)
    for x in workspace_samples(50, seed=13):
        v, xi1, xi2 = rng.normal(size=(3, 2))
        np.testing.assert_allclose(
            robot.dyn_regressor(x, v, xi1, xi2),
            robot._dyn_regressor_matrix(x, v, xi1, xi2),
            rtol=1e-12,
            atol=1e-13,
        )


def test_inverse_then_forward_dynamics_returns_the_acceleration(
    robot: ArasDiamond, true_p: ParameterSet
) -> None:
    rng = np.random.default_rng(8)
    p0 = no_friction(true_p)
    for x in workspace_samples(40, seed=8):
        v, acc = rng.normal(size=(2, 2))
        tau = inverse_dynamics(x, v, acc, params="published")
        np.testing.assert_allclose(robot.forward_dynamics(x, v, tau, p0), acc, atol=1e-9)
        # with friction, the plant needs J⁻ᵀ F_v ẋ more torque for the same acceleration
        jt = robot.jacobian_t(x, robot.actuator_positions(x, true_p), true_p.kin)
        tau_f = tau + np.linalg.solve(jt, true_p.dyn[36:] * v)
        np.testing.assert_allclose(robot.forward_dynamics(x, v, tau_f, true_p), acc, atol=1e-9)


def test_perturbed_parameters_change_the_plant(robot: ArasDiamond, true_p: ParameterSet) -> None:
    x, v, u = np.array([1.7, 1.0]), np.array([0.3, -0.5]), np.array([0.05, -0.02])
    # 20 % more inertia, same first moments: gravity no longer scales with M
    scale = np.ones(38)
    scale[:36].reshape(4, 9)[:, 3:] = 1.2
    heavier = ParameterSet(kin=true_p.kin, dyn=true_p.dyn * scale)
    a_true = robot.forward_dynamics(x, v, u, true_p)
    a_heavy = robot.forward_dynamics(x, v, u, heavier)
    assert np.abs(a_true - a_heavy).max() > 0.05 * np.abs(a_true).max()


# --------------------------------------------------------------------------- inverse_dynamics


def test_inverse_dynamics_parameter_sets_vector_and_gravity() -> None:
    x, v, acc = np.array([1.6, 0.9]), np.array([0.2, -0.4]), np.array([0.5, 0.3])
    tau_t2 = inverse_dynamics(x, v, acc)
    np.testing.assert_array_equal(tau_t2, inverse_dynamics(x, v, acc, params="table2"))
    tau_pub = inverse_dynamics(x, v, acc, params="published")
    np.testing.assert_array_equal(
        tau_pub, inverse_dynamics(x, v, acc, params=list(rigid_parameters("published")))
    )
    assert tau_pub.shape == (2,) and np.all(np.isfinite(tau_pub))
    assert 0.0 < np.abs(tau_t2 - tau_pub).max() < 0.2 * np.abs(tau_pub).max()
    # static torques scale with g; no gravity and no motion: no torque
    zero = np.zeros(2)
    g981 = inverse_dynamics(x, zero, zero, params="published")
    g10 = inverse_dynamics(x, zero, zero, params="published", gravity=[0.0, -10.0, 0.0])
    np.testing.assert_allclose(g10, g981 * 10.0 / 9.81, rtol=1e-12)
    np.testing.assert_array_equal(inverse_dynamics(x, zero, zero, gravity=[0, 0, 0]), zero)
    # gravity along the base axis z: the proximal links' centres of mass keep their
    # height, the distal links' do not, so a torque remains
    gz = inverse_dynamics(x, zero, zero, gravity=[0.0, 0.0, -9.81])
    assert np.abs(gz).max() > 1e-4
    # the static torque balances the model's gravity vector
    robot = ArasDiamond()
    jt = robot.jacobian_t(x, robot.actuator_positions(x, robot.true_parameters()), [1.0])
    np.testing.assert_allclose(jt @ g981, robot.gravity_vector(x, "published"), atol=1e-14)


def test_inverse_dynamics_refuses_wrong_length_and_names() -> None:
    x, z = np.array([1.6, 0.9]), np.zeros(2)
    with pytest.raises(ValueError, match="length 36"):
        inverse_dynamics(x, z, z, params=np.zeros(35))
    with pytest.raises(ValueError, match=r"length 36.*got shape \(38,\)"):
        inverse_dynamics(x, z, z, params=np.zeros(38))
    with pytest.raises(ValueError, match="unknown ARAS-Diamond parameter set"):
        inverse_dynamics(x, z, z, params="tableII")
    with pytest.raises(ValueError, match="gravity must be a finite base-frame 3-vector"):
        inverse_dynamics(x, z, z, gravity=[0.0, -9.81])
    with pytest.raises(ValueError, match="xddot must have shape"):
        inverse_dynamics(x, z, np.zeros(3))


def test_model_refuses_wrong_length_parameter_sets(robot: ArasDiamond) -> None:
    x, z = np.array([1.6, 0.9]), np.zeros(2)
    bad = ParameterSet(kin=np.array([1.0]), dyn=np.zeros(36))
    with pytest.raises(ValueError, match="length 38"):
        robot.forward_dynamics(x, z, z, bad)
    with pytest.raises(ValueError, match=r"cot alpha > 0"):
        robot.actuator_positions(x, ParameterSet(kin=np.array([1.0, 2.0]), dyn=np.zeros(38)))


# --------------------------------------------------------------------------- refusals

BAD_POSES = [
    (np.array([0.3, 0.0]), "pole"),
    (np.array([0.3, math.pi]), "pole"),
    (np.array([0.3, 2.0]), "no real A"),  # beyond γ = π/2
    (np.array([0.3, math.pi / 2]), "singular: sin A"),  # proximal links folded
    (np.array([0.3, -0.5]), "gamma must be in"),
    (np.array([np.nan, 1.0]), "not finite"),
]


@pytest.mark.parametrize(("x", "why"), BAD_POSES)
def test_poses_outside_the_workspace_are_refused_never_nan(
    robot: ArasDiamond, true_p: ParameterSet, x: np.ndarray, why: str
) -> None:
    assert robot.workspace_ok(x) is False
    z = np.zeros(2)
    calls = [
        lambda: robot.actuator_positions(x, true_p),
        lambda: inverse_dynamics(x, z, z),
        lambda: robot.forward_dynamics(x, z, z, true_p),
        lambda: robot.dyn_regressor(x, z, z, z),
        lambda: robot.mass_matrix(x),
    ]
    for call in calls:
        with pytest.raises(ValueError, match=why) as err:
            call()
        if not np.isnan(x).any():
            assert f"{x[1]:.6g}" in str(err.value)  # the message names the pose


def test_workspace_ok_inside_and_next_to_the_fold(robot: ArasDiamond) -> None:
    assert robot.workspace_ok(np.array([math.pi / 2, math.pi / 3]))
    assert robot.workspace_ok(np.array([0.0, math.pi / 2 - 1e-3]))
    assert not robot.workspace_ok(np.array([0.0, math.pi / 2 + 1e-3]))
    assert not robot.workspace_ok(np.array([0.0, 1.0, 2.0]))


def test_jt_terms_refuse_singular_measurements(robot: ArasDiamond) -> None:
    with pytest.raises(ValueError, match=r"singular: sin A"):
        robot.jt_terms(np.array([0.3, 1.0]), np.array([0.7, 0.7]))
    with pytest.raises(ValueError, match="pole"):
        robot.jt_terms(np.array([0.3, 0.0]), np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="not finite"):
        robot.jt_terms(np.array([0.3, np.inf]), np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="joint angles q"):
        robot.jt_terms(np.array([0.3, 1.0]), np.array([1.0, np.nan]))


# --------------------------------------------------------------------------- limits, bounds


def test_effort_limits_cover_trajectory_48(robot: ArasDiamond, true_p: ParameterSet) -> None:
    """With the true set and friction, (48) needs ≈ 0.55 N·m: the ±2 N·m limit is 3.6× that."""
    peak = 0.0
    for t in np.linspace(0.0, 2 * math.pi, 400):
        x, v, acc = trajectory_48(t)
        jt = robot.jacobian_t(x, robot.actuator_positions(x, true_p), true_p.kin)
        force = jt @ inverse_dynamics(x, v, acc, params="published") + true_p.dyn[36:] * v
        peak = max(peak, np.abs(np.linalg.solve(jt, force)).max())
    assert 0.4 < peak < robot.effort_max[0] / 3


def test_bounds_enclose_sampled_values(robot: ArasDiamond, true_p: ParameterSet) -> None:
    b = robot.bounds(true_p)
    assert 0.0 < b["lambda_min_M"] < b["lambda_max_M"]
    assert b["kappa_c"] > 0.0
    lo = np.array([b["phi_range_rad"][0], b["gamma_range_rad"][0]])
    hi = np.array([b["phi_range_rad"][1], b["gamma_range_rad"][1]])
    np.testing.assert_allclose(lo, [math.pi / 2 - math.pi / 9 - math.radians(5),
                                    math.pi / 3 - math.pi / 9 - math.radians(5)])  # fmt: skip
    rng = np.random.default_rng(9)
    worst = 0.0
    for _ in range(200):
        x = rng.uniform(lo, hi)
        ev = np.linalg.eigvalsh(robot.mass_matrix(x, true_p))
        assert ev[0] >= 0.99 * b["lambda_min_M"] and ev[1] <= 1.01 * b["lambda_max_M"]
        v, y = rng.normal(size=(2, 2))
        ratio = np.linalg.norm(robot.coriolis_matrix(x, v, true_p) @ y) / (
            np.linalg.norm(v) * np.linalg.norm(y)
        )
        worst = max(worst, ratio)
    assert worst <= 1.02 * b["kappa_c"]
    assert worst > 0.2 * b["kappa_c"]  # the bound is not vacuous
    with pytest.raises(ValueError, match="margin_rad"):
        robot.bounds(true_p, margin_rad=-0.1)
    with pytest.raises(ValueError, match="margin_rad"):
        robot.bounds(true_p, margin_rad=0.2)


def test_model_bounds_over_a_parameter_box(robot: ArasDiamond, true_p: ParameterSet) -> None:
    """Point box: the same figures as bounds(); 20 % box: encloses sampled members."""
    point = robot.model_bounds(true_p.dyn, true_p.dyn)
    ref = robot.bounds(true_p)
    for key in ("lambda_min_M", "lambda_max_M", "kappa_c"):
        assert point[key] == pytest.approx(ref[key], rel=0.01)
    assert (point["fv_min"], point["fv_max"]) == (0.008, 0.034)
    lo = np.minimum(0.8 * true_p.dyn, 1.2 * true_p.dyn)
    hi = np.maximum(0.8 * true_p.dyn, 1.2 * true_p.dyn)
    box = robot.model_bounds(lo, hi)
    assert 0.0 < box["lambda_min_M"] < point["lambda_min_M"]
    assert box["lambda_max_M"] > point["lambda_max_M"]
    assert box["kappa_c"] > point["kappa_c"]
    rng = np.random.default_rng(10)
    x_lo = np.array([ref["phi_range_rad"][0], ref["gamma_range_rad"][0]])
    x_hi = np.array([ref["phi_range_rad"][1], ref["gamma_range_rad"][1]])
    for _ in range(100):
        p = ParameterSet(kin=true_p.kin, dyn=rng.uniform(lo, hi))
        x = rng.uniform(x_lo, x_hi)
        ev = np.linalg.eigvalsh(robot.mass_matrix(x, p))
        assert box["lambda_min_M"] * 0.99 <= ev[0] and ev[1] <= box["lambda_max_M"] * 1.01
        v, y = rng.normal(size=(2, 2))
        c_y = robot.coriolis_matrix(x, v, p) @ y
        assert np.linalg.norm(c_y) <= 1.02 * box["kappa_c"] * np.linalg.norm(v) * np.linalg.norm(y)
    with pytest.raises(ValueError, match=r"violated for \['m1rho1_x'\]"):
        robot.model_bounds(hi + np.eye(38)[0], hi)
    with pytest.raises(ValueError, match="length 38"):
        robot.model_bounds(lo[:36], hi[:36])


def test_dyn_names_order_matches_46_47() -> None:
    assert DYN_NAMES[9:18] == (
        "m2rho2_x", "m2rho2_y", "m2rho2_z",
        "I2_xx", "I2_xy", "I2_xz", "I2_yy", "I2_yz", "I2_zz",
    )  # fmt: skip


# --------------------------------------------------------------------------- simulator hooks


def test_scalar_plant_kernel_matches_the_matrix_path(robot: ArasDiamond, true_p: ParameterSet) -> None:
    """forward_dynamics (scalar kernel) against M⁻¹(Jᵀu − Cẋ − G − F_v ẋ) from the matrices."""
    rng = np.random.default_rng(11)
    accel = robot.accel_function(true_p)
    for x in workspace_samples(60, seed=11):
        v, u = rng.normal(size=(2, 2))
        jt = robot.jacobian_t(x, robot.actuator_positions(x, true_p), true_p.kin)
        rhs = (
            jt @ u
            - robot.coriolis_matrix(x, v, true_p) @ v
            - robot.gravity_vector(x, true_p)
            - true_p.dyn[36:] * v
        )
        expected = np.linalg.solve(robot.mass_matrix(x, true_p), rhs)
        np.testing.assert_allclose(accel(*x, *v, *u), expected, rtol=1e-10, atol=1e-10)
        np.testing.assert_array_equal(robot.forward_dynamics(x, v, u, true_p), accel(*x, *v, *u))
    with pytest.raises(ValueError, match="no real A"):
        accel(0.0, 2.0, 0.0, 0.0, 0.0, 0.0)


def test_actuator_function_and_workspace_box(robot: ArasDiamond, true_p: ParameterSet) -> None:
    ik = robot.actuator_function(true_p)
    for x in workspace_samples(10, seed=12):
        np.testing.assert_array_equal(ik(*x), robot.actuator_positions(x, true_p))
    lo, hi = robot.workspace_box(0.05)
    assert lo == (-math.inf, 0.05) and hi == (math.inf, math.pi / 2 - 0.05)
    with pytest.raises(ValueError, match=r"margin = 1.0 rad must be in \[0, pi/4\)"):
        robot.workspace_box(1.0)


def test_kinematic_parameter_sets_the_plant_geometry(robot: ArasDiamond) -> None:
    """A set with cot α ≠ 1 describes a robot with another α: its IK closes its own loop."""
    other = ParameterSet(kin=np.array([1.2]), dyn=robot.true_parameters().dyn)
    alpha = math.atan2(1.0, 1.2)
    x = np.array([0.5, 0.8])
    q = robot.actuator_positions(x, other)
    d = np.array([math.sin(0.8) * math.cos(0.5), math.sin(0.8) * math.sin(0.5), math.cos(0.8)])
    for th in q:
        u = np.array([math.sin(alpha) * math.cos(th), math.sin(alpha) * math.sin(th),
                      math.cos(alpha)])  # fmt: skip
        assert u @ d == pytest.approx(math.cos(math.pi / 4), abs=1e-13)
    assert np.abs(q - robot.actuator_positions(x, robot.true_parameters())).max() > 0.01


# --- compiled kernels (numba) against the scalar fallback --------------------------------


@pytest.fixture()
def kernels():  # noqa: ANN201
    from control.robots import diamond as dia

    ks = dia.compiled_kernels()
    if ks is None:
        pytest.skip("numba is not installed (or PARADAPT_NO_NUMBA is set): the scalar path runs")
    return ks


def test_compiled_accel_and_regressor_equal_the_scalar_path(
        robot: ArasDiamond, true_p: ParameterSet, kernels: dict) -> None:
    from control.robots import diamond as dia

    alpha, theta = robot._resolve(true_p)
    prm = np.ascontiguousarray(theta.reshape(4, 9))
    g = [float(v) for v in robot.gravity]
    fv = [float(v) for v in true_p.dyn[36:]]
    scalar = robot.accel_function(true_p)
    bb, pp, rt = np.empty((4, 6)), np.empty((4, 6)), np.empty((4, 9))
    out = np.empty((2, 38))
    rng = np.random.default_rng(5)
    for x in workspace_samples(200, seed=21):
        v, u, s1, s2 = (rng.normal(size=2) for _ in range(4))
        a = kernels["accel"](alpha, prm, *g, *fv, *x, *v, *u, bb, pp, rt)
        np.testing.assert_allclose(a, scalar(*x, *v, *u), rtol=1e-12, atol=1e-12)
        assert kernels["regressor"](dia.ALPHA_RAD, *g, *x, *v, *s1, *s2, out)
        ref = np.array(dia._scalar_regressor(dia.ALPHA_RAD, tuple(g), tuple(x), tuple(v),
                                             tuple(s1), tuple(s2)))
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
    # outside the workspace: NaN from the kernel, and the public call still names the pose
    assert math.isnan(kernels["accel"](alpha, prm, *g, *fv, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0,
                                       bb, pp, rt)[0])
    assert not kernels["regressor"](dia.ALPHA_RAD, *g, 0.0, 2.0, 0, 0, 0, 0, 0, 0, out)
    with pytest.raises(ValueError, match="no real A"):
        robot.dyn_regressor(np.array([0.0, 2.0]), np.zeros(2), np.zeros(2), np.zeros(2))


def test_compiled_plant_integration_equals_the_scalar_rk4(
        robot: ArasDiamond, true_p: ParameterSet, kernels: dict) -> None:
    from control.robots import diamond as dia
    from sim_backend.plant import Plant

    fast = Plant(robot, true_p, [0.3, 0.7], [0.2, -0.1], substep_s=2.5e-4)
    prev = dia.use_compiled(False)
    try:
        slow = Plant(robot, true_p, [0.3, 0.7], [0.2, -0.1], substep_s=2.5e-4)
    finally:
        dia.use_compiled(prev)
    assert fast._adv is not None and slow._adv is None
    rng = np.random.default_rng(2)
    for _ in range(300):
        u = rng.uniform(-0.3, 0.3, size=2)
        fast.set_efforts(u)
        slow.set_efforts(u)
        fast.advance(1e-3)
        slow.advance(1e-3)
        np.testing.assert_allclose(fast.x + fast.xdot, slow.x + slow.xdot, rtol=1e-12, atol=1e-12)
    # driven out of the workspace, the compiled plant raises the scalar path's error
    far = Plant(robot, true_p, [0.0, 1.5], [0.0, 30.0], substep_s=2.5e-4)
    with pytest.raises(ValueError, match="ARAS-Diamond pose"):
        for _ in range(200):
            far.advance(1e-3)


def test_default_diamond_run_is_the_same_with_and_without_the_kernels(
        tmp_path: object, kernels: dict) -> None:
    from pathlib import Path

    from control.robots import diamond as dia
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    scn = load_scenario("diamond", duration_s=3.0)
    fast = run_built(build(scn), Path(str(tmp_path)) / "fast")
    prev = dia.use_compiled(False)
    try:
        slow = run_built(build(scn), Path(str(tmp_path)) / "slow")
    finally:
        dia.use_compiled(prev)
    for s in (fast, slow):
        s.pop("wall_time_s")
    for k in ("rms_error", "steady_rms_error", "max_error", "steady_max_error", "itae"):
        np.testing.assert_allclose(fast[k], slow[k], rtol=0, atol=1e-12)
    # the summary's efforts are the logged ones at full precision (they were the CSV's 9
    # digits, which hid the compiled step's other summation order: ~1e-11 relative)
    for k in ("tension_min_n", "tension_max_n"):
        np.testing.assert_allclose(fast[k], slow[k], rtol=1e-9, atol=1e-12)
    # the compiled step sums in another order: its rounding, integrated over 3 s by the
    # adaptation, leaves estimates equal to ~1e-11 relative (1e-13 absolute)
    np.testing.assert_allclose(list(fast["estimates"].values()), list(slow["estimates"].values()),
                               rtol=1e-9, atol=1e-12)
    assert fast["faults"] == slow["faults"] == [] and fast["saturations"] == slow["saturations"]


@pytest.mark.parametrize("controller", ["theorem1", "nominal"])
def test_fused_theorem1_step_equals_the_generic_step(controller: str, kernels: dict) -> None:
    from control.laws import make_law
    from control.robots import diamond as dia
    from control.types import Measurement, Reference
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario

    b = build(load_scenario("diamond", controller=controller, duration_s=1.0))
    fast = b.law
    assert type(fast).__name__ == "DiamondTheorem1"
    generic = make_law(controller, b.robot, fast.gains, fast.effort, fast.theta_k0,
                       fast.theta_m0, fast.box_k, fast.box_m)
    assert type(generic) is not type(fast)
    rng = np.random.default_rng(9)
    for i in range(0, 1000, 20):
        x = np.array(b.ref[0][i]) + rng.normal(scale=0.02, size=2)
        q = b.robot.actuator_positions(x + rng.normal(scale=1e-3, size=2), b.true)
        meas = Measurement(0.0, tuple(x), tuple(q))
        ref = Reference(*(tuple(v[i]) for v in b.ref))
        st = generic.init_state(0.0, b.period_s, meas, ref)
        fast.init_state(0.0, b.period_s, meas, ref)
        st = st._replace(qc=tuple(rng.normal(scale=5.0, size=2)),
                         theta_m=tuple(np.asarray(st.theta_m) * rng.uniform(0.9, 1.1, 38)))
        cg, sg = generic.update(0.0, 1e-3, meas, ref, st)
        cf, sf = fast.update(0.0, 1e-3, meas, ref, st)
        np.testing.assert_allclose(cf.u, cg.u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cf.nu, cg.nu, rtol=1e-12, atol=1e-12)
        assert cf.saturated == cg.saturated and sf.saturations == sg.saturations
        np.testing.assert_allclose(sf.qc, sg.qc, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(sf.theta_m, sg.theta_m, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(sf.theta_k, sg.theta_k, rtol=1e-12, atol=1e-15)
    # saturation: a large error drives both to the same limits
    meas = Measurement(0.0, (b.ref[0][0][0] + 0.3, b.ref[0][0][1]), tuple(
        b.robot.actuator_positions(np.array(b.ref[0][0]) + [0.3, 0.0], b.true)))
    ref = Reference(*(tuple(v[0]) for v in b.ref))
    st = generic.init_state(0.0, b.period_s, meas, ref)
    cg, _ = generic.update(0.0, 1e-3, meas, ref, st)
    cf, _ = fast.update(0.0, 1e-3, meas, ref, st)
    assert cg.saturated == cf.saturated == 2
    np.testing.assert_array_equal(cf.u, cg.u)
    # without the kernels the build keeps the generic law
    prev = dia.use_compiled(False)
    try:
        assert type(build(load_scenario("diamond", duration_s=0.1)).law).__name__ == "Theorem1"
    finally:
        dia.use_compiled(prev)


def test_compiled_model_bounds_equal_the_numpy_path(robot: ArasDiamond, kernels: dict) -> None:
    from control.robots import diamond as dia

    dyn = robot.nominal_parameters().dyn
    lo, hi = dyn * 0.8, dyn * 1.2
    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    fast = robot.model_bounds(lo, hi)
    prev = dia.use_compiled(False)
    try:
        slow = robot.model_bounds(lo, hi)
    finally:
        dia.use_compiled(prev)
    assert fast.keys() == slow.keys()
    for k in fast:
        assert fast[k] == pytest.approx(slow[k], rel=1e-12, abs=1e-15), k


def test_fused_step_called_twice_with_one_state_gives_the_same_result(kernels: dict) -> None:
    from control.types import Measurement, Reference
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario

    b = build(load_scenario("diamond", duration_s=0.5))
    law = b.law
    x = np.array(b.ref[0][100]) + 0.01
    meas = Measurement(0.0, tuple(x), tuple(b.robot.actuator_positions(x, b.true)))
    ref = Reference(*(tuple(v[100]) for v in b.ref))
    st0 = law.init_state(0.0, 1e-3, meas, ref)
    c1, st1 = law.update(0.0, 1e-3, meas, ref, st0)
    c2a, st2a = law.update(0.0, 1e-3, meas, ref, st1)  # the arrays carried over
    c2b, st2b = law.update(0.0, 1e-3, meas, ref, st1)  # the same state again
    assert st2a == st2b and np.array_equal(c2a.u, c2b.u)
    assert st2a.theta_m != st1.theta_m
