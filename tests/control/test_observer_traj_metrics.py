"""Observer discretisation, trajectories, metrics, projection, stability checker."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import cont2discrete

from control.metrics import tracking_metrics
from control.observer import observer_coefficients, observer_initial_state
from control.projection import box_about, project
from control.stability import check_conditions
from control.trajectories import MinimumJerk, circle, figure_eight, make_trajectory


@pytest.mark.parametrize("delta,T", [(100.0, 1e-3), (100.0, 1e-2), (50.0, 4e-2), (1000.0, 1e-3)])
def test_discrete_observer_is_the_zoh_discretisation(delta: float, T: float) -> None:
    a, b = observer_coefficients(delta, T)
    ad, bd, *_ = cont2discrete((np.array([[-delta]]), np.array([[-delta**2]]),
                                np.array([[1.0]]), np.array([[delta]])), T, method="zoh")
    assert a == pytest.approx(float(ad[0, 0]), rel=1e-12)
    assert b == pytest.approx(float(bd[0, 0]), rel=1e-12)


def test_discrete_observer_matches_continuous_filter_on_held_input() -> None:
    """With X̃ held over each period the discrete ν equals the continuous one at the samples."""
    delta, T = 100.0, 1e-3
    a, b = observer_coefficients(delta, T)
    ts = np.arange(0, 0.2, T)
    e = 0.01 * np.sin(2 * math.pi * 3 * ts) + 0.002 * ts
    qc = observer_initial_state(delta, (e[0],))[0]
    nu_d = []
    for ek in e:
        nu_d.append(qc + delta * ek)
        qc = a * qc + b * ek
    qc_c = observer_initial_state(delta, (e[0],))[0]
    nu_c = [qc_c + delta * e[0]]
    for k in range(len(ts) - 1):
        sol = solve_ivp(lambda t, q, ek=e[k]: -delta * q - delta**2 * ek, (0, T), [qc_c],
                        rtol=1e-12, atol=1e-14)
        qc_c = sol.y[0, -1]
        nu_c.append(qc_c + delta * e[k + 1])
    np.testing.assert_allclose(nu_d, nu_c, atol=1e-9)


def test_observer_converges_to_velocity_error() -> None:
    """On a sampled ramp the ZOH filter settles at v·δT/(1 − e^{−δT}) at the sample instants
    (1.0508 v at δT = 0.1: the held staircase's derivative is sampled just after each step)."""
    delta, T = 100.0, 1e-3
    a, b = observer_coefficients(delta, T)
    qc, v = 0.0, 0.3
    for k in range(500):
        e = v * k * T
        nu = qc + delta * e
        qc = a * qc + b * e
    assert nu == pytest.approx(v * delta * T / (1 - math.exp(-delta * T)), rel=1e-9)


def test_observer_refuses_bad_gains() -> None:
    with pytest.raises(ValueError, match="delta"):
        observer_coefficients(0.0, 1e-3)
    with pytest.raises(ValueError, match="period_s"):
        observer_coefficients(100.0, -1.0)


@pytest.mark.parametrize("traj", [figure_eight(), circle(), MinimumJerk((0.8, 0.7), (1.2, 1.0), 3.0, 1.0)])
def test_trajectory_derivatives_are_analytic(traj) -> None:  # noqa: ANN001
    ts = np.linspace(0.0, 6.0, 301)
    h = 1e-5
    x, xd, xdd = traj.sample_many(ts)
    xp, xdp, _ = traj.sample_many(ts + h)
    xm, xdm, _ = traj.sample_many(ts - h)
    np.testing.assert_allclose(xd, (xp - xm) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(xdd, (xdp - xdm) / (2 * h), atol=1e-4)


def test_figure_eight_is_equation_40() -> None:
    t = np.array([0.0, 1.3, 4.7])
    x, _, _ = figure_eight().sample_many(t)
    np.testing.assert_allclose(x[:, 0], 1 - 0.2 * np.cos(2 * np.pi / 5 * t), atol=1e-15)
    np.testing.assert_allclose(x[:, 1], 0.82 + 0.1 * np.sin(4 * np.pi / 5 * t), atol=1e-15)


def test_min_jerk_ends_at_rest_at_the_goal() -> None:
    traj = MinimumJerk((0.8, 0.7), (1.2, 1.0), 2.0)
    x, xd, xdd = traj.sample_many(np.array([0.0, 2.0, 5.0]))
    np.testing.assert_allclose(x[1], (1.2, 1.0))
    np.testing.assert_allclose(xd[1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(xdd[2], 0.0, atol=1e-12)


def test_unknown_trajectory_kind_is_refused() -> None:
    with pytest.raises(ValueError, match="allowed: figure_eight"):
        make_trajectory("spiral")
    with pytest.raises(ValueError, match=r"needs trajectory.start, trajectory.goal, trajectory.duration_s"):
        make_trajectory("min_jerk")
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['radius'\]"):
        make_trajectory("figure_eight", radius=1.0)


def test_metrics_on_known_signals() -> None:
    t = np.arange(0, 10.0001, 0.001)
    err = np.column_stack([np.full_like(t, 0.002), np.where(t < 5, 0.01, 0.001)])
    m = tracking_metrics(t, err)
    assert m["rms_error"][0] == pytest.approx(0.002)
    assert m["steady_rms_error"][1] == pytest.approx(0.001, rel=1e-3)
    assert m["max_error"][1] == pytest.approx(0.01)
    assert m["steady_max_error"][1] == pytest.approx(0.001)
    assert m["itae"][0] == pytest.approx(0.002 * 50.0, rel=1e-6)  # ∫ t·0.002 dt over [0, 10]


def test_projection_box() -> None:
    lo, hi = box_about([2.0, -1.0], 0.15)
    np.testing.assert_allclose(lo, [1.7, -1.15])
    np.testing.assert_allclose(hi, [2.3, -0.85])
    assert project([3.0, -1.0], lo, hi) == [2.3, -1.0]
    with pytest.raises(ValueError, match="range"):
        box_about([1.0], 1.5)


def test_stability_checker_reports_which_condition_fails() -> None:
    ok = check_conditions(K1=[10, 10], K2=[50, 50], rho=0.1, delta=1e4, n=2, lambda_min_M=0.2,
                          lambda_max_M=0.3, kappa_c=0.0, kappa_xd=0.36)
    assert ok["(15)"]["satisfied"] and ok["(59)"]["satisfied"] and ok["(63)"]["satisfied"]
    assert ok["(59)"]["bound"] == pytest.approx(0.2 / 0.3)
    bad = check_conditions(K1=[10, 10], K2=[50, 50], rho=1.0, delta=100, n=2, lambda_min_M=0.2,
                           lambda_max_M=0.3, kappa_c=0.0, kappa_xd=0.36)
    assert not bad["(59)"]["satisfied"]
    assert "(59) fails" in bad["summary"]
    assert bad["(59)"]["margin"] == pytest.approx(0.2 / 0.3 - 1.0)
