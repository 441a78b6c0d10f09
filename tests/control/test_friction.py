"""The friction terms of the laws (control/friction.py): sign convention against the
plant's, routing, the law unchanged with them off, the adaptation's direction."""

from __future__ import annotations

import numpy as np
import pytest

from control.friction import FrictionTerms
from control.laws import EffortConfig, Gains, Remark1, Theorem1Fast, Theorem1FastFriction, make_law
from control.projection import box_about
from control.robots.kamal import KamalOlMolk
from control.types import Measurement, Reference

ROBOT = KamalOlMolk()
TRUE = ROBOT.true_parameters()
GAINS = Gains((10.0, 10.0), (50.0, 50.0), 100.0, 1.0, (5.0,), (0.05, 0.05))
EFFORT = EffortConfig(2.0, 80.0, 0.9, 0.1, (0.0,) * 3, (80.0,) * 3)
K0, M0 = (2.16, 1.8), (0.25,)


def terms(theta0: tuple[float, ...] = (0.0,) * 11, gain: float = 0.0, drive: bool = True,
          inertia: bool = False, static: bool = False) -> FrictionTerms:
    return FrictionTerms(m=3, n=2, drive=drive, inertia=inertia, static=static, width=2e-3,
                         static_width=2e-3, rate="desired", theta0=theta0,
                         lo=(0.0,) * 11, hi=(10.0,) * 11, gain=(gain,) * 11)


def law(name: str = "theorem1_friction", fr: FrictionTerms | None | str = "zero"):  # noqa: ANN201
    return make_law(name, ROBOT, GAINS, EFFORT, K0, M0, box_about(K0, 0.15),
                    box_about(M0, 0.15), friction=terms() if fr == "zero" else fr)  # type: ignore[arg-type]


def _step(lw, x=(1.0, 0.8), xd=(0.2, -0.1), xdd=(0.0, 0.0)):  # noqa: ANN001, ANN201
    q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
    ref = Reference(x, xd, xdd)
    meas = Measurement(0.0, x, q)
    st = lw.init_state(0.0, 1e-3, meas, ref)
    return lw.update(0.0, 1e-3, meas, ref, st), q, ref


def test_with_zero_estimates_and_gains_the_friction_law_is_theorem1() -> None:
    """θ̂_f = 0 and Γ_f = 0: the same command and estimates as Theorem 1, cycle for cycle."""
    plain = law("theorem1", None)
    assert isinstance(plain, Theorem1Fast)
    fr = law()
    rng = np.random.default_rng(1)
    for _ in range(50):
        x = (rng.uniform(0.7, 1.3), rng.uniform(0.6, 1.0))
        q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
        ref = Reference(tuple(rng.uniform([0.7, 0.6], [1.3, 1.0])),
                        tuple(rng.normal(0, 0.3, 2)), tuple(rng.normal(0, 0.5, 2)))
        meas = Measurement(0.0, x, q)
        s1 = plain.init_state(0.0, 1e-3, meas, ref)
        s2 = fr.init_state(0.0, 1e-3, meas, ref)
        c1, n1 = plain.update(0.0, 1e-3, meas, ref, s1)
        c2, n2 = fr.update(0.0, 1e-3, meas, ref, s2)
        np.testing.assert_allclose(c1.u, c2.u, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(n1.theta_k, n2.theta_k, rtol=1e-12)
        np.testing.assert_allclose(n1.theta_m, n2.theta_m, rtol=1e-12)
        assert n2.theta_f == (0.0,) * 11


def test_the_compensation_has_the_plants_sign_cable_paid_out_commands_less() -> None:
    """The plant's tension is u + F_c sgn(l̇) (docs/simulation/plant-effects.md): a cable paid
    out (l̇ > 0) is braked by its drum, so the law commands F̂_c less on it and F̂_c more on a
    cable reeled in; a viscous estimate adds F̂_v·(−l̇)."""
    x, xd = np.array([1.0, 0.8]), np.array([0.3, 0.2])
    # the cables' desired rates from the inverse kinematics
    h = 1e-6
    ldot = (ROBOT.actuator_positions(x + h * xd, TRUE)
            - ROBOT.actuator_positions(x - h * xd, TRUE)) / (2 * h)
    assert np.all(np.abs(ldot) > 0.05)  # every cable moves (the sign is saturated)
    (c0, _), _, _ = _step(law(fr=terms()), xd=tuple(xd))
    (c1, _), _, _ = _step(law(fr=terms((1.5,) * 3 + (0.0,) * 8)), xd=tuple(xd))
    np.testing.assert_allclose(np.asarray(c1.u) - np.asarray(c0.u), -1.5 * np.sign(ldot),
                               atol=1e-6)
    (c2, _), _, _ = _step(law(fr=terms((0.0,) * 3 + (4.0,) * 3 + (0.0,) * 5)), xd=tuple(xd))
    np.testing.assert_allclose(np.asarray(c2.u) - np.asarray(c0.u), -4.0 * ldot, rtol=1e-6)


def test_the_reflected_inertia_adds_md_times_the_cables_acceleration() -> None:
    """m̂_d·v̇ with v̇ = Ĵ Ẍ_d + J̇̂ Ẋ_d: against the inverse kinematics' second derivative
    along the reference (x + t ẋ + t² ẍ / 2), to the finite difference's accuracy."""
    x, xd, xdd = np.array([1.0, 0.8]), np.array([0.2, -0.1]), np.array([-0.5, 0.3])
    h = 1e-4

    def q_at(t: float) -> np.ndarray:
        return ROBOT.actuator_positions(x + t * xd + 0.5 * t * t * xdd, TRUE)

    lddot = (q_at(h) - 2 * q_at(0.0) + q_at(-h)) / h ** 2
    fr0 = terms(drive=False, inertia=True)
    fr1 = terms((0.0,) * 6 + (1.1,) * 3 + (0.0,) * 2, drive=False, inertia=True)
    (c0, _), _, _ = _step(law(fr=fr0), tuple(x), tuple(xd), tuple(xdd))
    (c1, _), _, _ = _step(law(fr=fr1), tuple(x), tuple(xd), tuple(xdd))
    # the tension u + m_d l̈: the command carries −m̂_d l̈ (v = −l̇)
    np.testing.assert_allclose(np.asarray(c1.u) - np.asarray(c0.u), -1.1 * lddot, atol=2e-3)


def test_remark2_static_friction_adds_fs_sgn_xdot_in_task_space() -> None:
    """Remark 2: Ĵᵀ (u − u₀) = F̂_s sgn(Ẋ_d) per task axis."""
    fr0 = terms(drive=False, static=True)
    fr1 = terms((0.0,) * 9 + (0.3, 0.2), drive=False, static=True)
    (c0, _), q, _ = _step(law(fr=fr0))
    (c1, _), _, _ = _step(law(fr=fr1))
    y0, yk = ROBOT.jt_terms(np.array([1.0, 0.8]), np.asarray(q))
    jt = y0 + np.tensordot(np.asarray(K0), yk, axes=1)
    np.testing.assert_allclose(jt @ (np.asarray(c1.u) - np.asarray(c0.u)), [0.3, -0.2],
                               atol=1e-6)


def test_an_error_behind_a_cable_paid_out_raises_its_coulomb_estimate() -> None:
    """The adaptation's direction: the platform lagging behind a reference that moves it
    away from an anchor (cable paid out, braked by its drum) raises that drive's F̂_c."""
    lw = law(fr=terms(gain=10.0))
    x_d = np.array([1.0, 0.8])
    xd = np.array([0.2, 0.0])  # moving right: cables to the left anchors are paid out
    x = tuple(x_d - np.array([0.002, 0.0]))  # behind
    q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
    ref = Reference(tuple(x_d), tuple(xd), (0.0, 0.0))
    meas = Measurement(0.0, x, q)
    st = lw.init_state(0.0, 1e-3, meas, ref)
    _, new = lw.update(0.0, 1e-3, meas, ref, st)
    h = 1e-6
    ldot = (ROBOT.actuator_positions(x_d + h * xd, TRUE)
            - ROBOT.actuator_positions(x_d - h * xd, TRUE)) / (2 * h)
    for i in range(3):
        if ldot[i] > 0.01:
            assert new.theta_f[i] > 0.0, (i, new.theta_f)


def test_routing_and_refusals() -> None:
    with pytest.raises(ValueError, match="needs a friction term on"):
        make_law("theorem1_friction", ROBOT, GAINS, EFFORT, K0, M0, box_about(K0, 0.15),
                 box_about(M0, 0.15))
    with pytest.raises(ValueError, match="no friction terms"):
        Theorem1Fast(ROBOT, GAINS, EFFORT, K0, M0, box_about(K0, 0.15), box_about(M0, 0.15),
                     friction=terms())
    # theorem1 with a term on runs the scalar step with the friction terms
    # (tests/control/test_friction_fast.py compares it with the generic Theorem1)
    assert type(law("theorem1")) is Theorem1FastFriction
    assert type(law("remark1_friction")) is Remark1
    nom = law("nominal_friction")
    assert nom.name == "nominal_friction" and not nom.adaptive
    with pytest.raises(ValueError, match="friction.theta0 has 10 entries; needs 11"):
        FrictionTerms(3, 2, True, False, False, 1e-3, 1e-3, "desired", (0.0,) * 10,
                      (0.0,) * 11, (1.0,) * 11, (1.0,) * 11)
    with pytest.raises(ValueError, match="friction.rate='measured' unknown; allowed: desired, "
                                         "observer"):
        FrictionTerms(3, 2, True, False, False, 1e-3, 1e-3, "measured", (0.0,) * 11,
                      (0.0,) * 11, (1.0,) * 11, (1.0,) * 11)


def test_the_gradient_filter_and_the_error_schedule() -> None:
    """gradient_signal: off, Ĵ s itself with multipliers 1 and no state; the low-pass
    reaches 1 − e⁻¹ of a step in τ; the schedule's multiplier goes from 1 (error at the
    noise's level) to ``boost`` (error far above ``boost_level``), half-way at r = δ²."""
    import dataclasses

    from control.friction import adapt, aux_size, gradient_signal

    base = terms(gain=10.0)
    js = np.array([0.01, -0.02, 0.0])
    z, mult, aux = gradient_signal(base, (), 1e-3, js)
    assert aux == () and aux_size(base) == 0
    np.testing.assert_array_equal(z, js)
    np.testing.assert_array_equal(mult, np.ones(3))
    filt = dataclasses.replace(base, gradient_filter_s=0.1)
    aux, step = (), np.ones(3)
    for _ in range(100):  # 0.1 s at 1 ms
        z, mult, aux = gradient_signal(filt, aux, 1e-3, step)
    np.testing.assert_allclose(z, 1.0 - (1.0 - 1e-2) ** 100, rtol=1e-12)  # ≈ 1 − e⁻¹
    assert len(aux) == 6 and np.all(mult == 1.0)
    boost = dataclasses.replace(base, boost=10.0, boost_level=1e-3, boost_time_s=1e-3)
    _, quiet, _ = gradient_signal(boost, (), 1e-3, np.full(3, 1e-5))
    _, half, _ = gradient_signal(boost, (), 1e-3, np.full(3, 1e-3))
    _, loud, _ = gradient_signal(boost, (), 1e-3, np.full(3, 1.0))
    assert np.all(quiet < 1.001) and np.allclose(half, 5.5) and np.allclose(loud, 10.0)
    # the multiplier scales each actuator's Coulomb, viscous and inertia steps, not the
    # static ones
    rows = np.ones((3, 3))
    th0 = np.full(11, 1.0)
    one = np.asarray(adapt(base, th0, 1e-3, rows, np.ones(2), -js, np.ones(2)))
    ten = np.asarray(adapt(base, th0, 1e-3, rows, np.ones(2), -js, np.ones(2),
                           mult=np.full(3, 10.0)))
    np.testing.assert_allclose((ten - th0)[:9], 10.0 * (one - th0)[:9], rtol=1e-12)
    static = dataclasses.replace(base, static=True)
    one_s = np.asarray(adapt(static, th0, 1e-3, rows, np.ones(2), -js, np.ones(2)))
    ten_s = np.asarray(adapt(static, th0, 1e-3, rows, np.ones(2), -js, np.ones(2),
                             mult=np.full(3, 10.0)))
    assert np.any(one_s[9:] != th0[9:])
    np.testing.assert_array_equal(ten_s[9:], one_s[9:])
    with pytest.raises(ValueError, match="boost=0.5"):
        dataclasses.replace(base, boost=0.5)


def test_the_least_squares_gain() -> None:
    """ls_gain: off, no gain and the state unchanged; Q = I is the gradient law; Q shrinks
    along the excited direction φ̄ = G^½ (sgn_ε(v), v) and not across it, its eigenvalues
    never leave [floor, ceiling]."""
    import dataclasses

    from control.friction import adapt, aux_size, gradient_signal, ls_gain

    base = terms(gain=10.0)
    gain, aux = ls_gain(base, (1.0, 2.0), 1e-3, np.ones((3, 3)))
    assert gain is None and aux == (1.0, 2.0)
    ls = dataclasses.replace(base, gain=(10.0,) * 3 + (100.0,) * 3 + (10.0,) * 5,
                             ls_rate=1e-12, ls_floor=0.1, ls_ceiling=2.0, ls_initial=1.0)
    assert aux_size(ls) == 15
    rows = np.array([[1.0, -1.0, 0.5], [0.3, -0.3, 0.1], [0.0, 0.0, 0.0]])
    js = np.array([0.01, -0.02, 0.03])
    z, mult, aux = gradient_signal(ls, (), 1e-3, js)
    g, aux = ls_gain(ls, aux, 1e-3, rows)
    th0 = np.full(11, 1.0)
    plain = np.asarray(adapt(ls, th0, 1e-3, rows, np.ones(2), js, np.ones(2)))
    with_ls = np.asarray(adapt(ls, th0, 1e-3, rows, np.ones(2), js, np.ones(2), ls=g))
    np.testing.assert_allclose(with_ls, plain, rtol=1e-9)
    fast = dataclasses.replace(ls, ls_rate=1.0)
    aux = ()
    for _ in range(5000):
        _, _, aux = gradient_signal(fast, aux, 1e-3, js)
        g, aux = ls_gain(fast, aux, 1e-3, rows)
    gh = np.sqrt([10.0, 100.0])
    q = g / np.outer(gh, gh)[None]
    for i in range(3):
        w = np.linalg.eigvalsh(q[i])
        assert 0.1 - 1e-12 <= w[0] <= w[1] <= 2.0 + 1e-12
        phi = rows[:2, i] * gh
        along, across = phi / np.linalg.norm(phi), np.array([-phi[1], phi[0]]) / np.linalg.norm(phi)
        assert along @ q[i] @ along < 0.11 and across @ q[i] @ across > 0.99
    with pytest.raises(ValueError,
                       match=r"ls_initial=0.2 must lie in \[ls_floor, ls_ceiling\] = \[0.5, 2.0\]"):
        dataclasses.replace(ls, ls_floor=0.5, ls_initial=0.2)
    with pytest.raises(ValueError, match=r"friction.ls_rate=-1.0 must be >= 0"):
        dataclasses.replace(ls, ls_rate=-1.0)
