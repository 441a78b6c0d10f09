"""The scalar friction step (control.laws.Theorem1FastFriction) against the generic numpy
law it is written from (Theorem1 with the friction terms), cycle for cycle and over
closed-loop runs, with each term and option of control.friction on."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from control.friction import FrictionTerms, clip_eigenvalues2
from control.laws import (
    AdaptConfig,
    EffortConfig,
    Gains,
    Theorem1,
    Theorem1Fast,
    Theorem1FastFriction,
    make_law,
)
from control.projection import box_about
from control.robots.kamal import KamalOlMolk
from control.types import Measurement, Reference

ROBOT = KamalOlMolk()
TRUE = ROBOT.true_parameters()
GAINS = Gains((10.0, 10.0), (50.0, 50.0), 100.0, 0.1, (5.0,), (2.0, 2.0))
EFFORT = EffortConfig(2.0, 80.0, 0.9, 0.1, (0.0,) * 3, (80.0,) * 3)
K0, M0 = (2.16, 1.8), (0.25,)
ARGS = (ROBOT, GAINS, EFFORT, K0, M0, box_about(K0, 0.15), box_about(M0, 0.15))

#: every term on, the observer's rate, the filter, the boost and the least-squares gain
ALL = FrictionTerms(
    m=3, n=2, drive=True, inertia=True, static=True, width=2e-3, static_width=2e-3,
    rate="observer", theta0=(1.0,) * 3 + (2.0,) * 3 + (0.1,) * 3 + (0.5,) * 2,
    lo=(0.0,) * 11, hi=(10.0,) * 3 + (20.0,) * 3 + (5.0,) * 3 + (2.0,) * 2,
    gain=(10.0,) * 3 + (100.0,) * 3 + (5.0,) * 3 + (50.0,) * 2, gradient_filter_s=0.1,
    boost=10.0, boost_level=4e-3, boost_time_s=0.3, ls_rate=0.05, ls_norm=4.0,
    ls_forget_per_s=0.2, ls_floor=0.2, ls_ceiling=4.0, ls_initial=4.0)
#: the gradient law alone (no filter, boost or least squares), drive terms, desired rate
PLAIN = dataclasses.replace(ALL, inertia=False, static=False, rate="desired",
                            gradient_filter_s=0.0, boost=1.0, ls_rate=0.0)
#: the least-squares gain forced to its floor and ceiling within a few hundred cycles
CLIPPED = dataclasses.replace(ALL, ls_rate=5e4, ls_forget_per_s=50.0, ls_floor=0.5,
                              ls_ceiling=1.5, ls_initial=1.0)
#: friction estimates of 30 N at each drum: the command meets the drive limits
LARGE = dataclasses.replace(ALL, theta0=(30.0,) * 3 + (2.0,) * 3 + (0.1,) * 3 + (0.5,) * 2,
                            hi=(40.0,) * 3 + (20.0,) * 3 + (5.0,) * 3 + (2.0,) * 2)

CASES = {
    "all-terms": (ALL, "theorem1_friction", AdaptConfig()),
    "gradient-only": (PLAIN, "theorem1_friction", AdaptConfig()),
    "ls-clipped": (CLIPPED, "theorem1_friction", AdaptConfig()),
    "leakage-freeze": (LARGE, "theorem1_friction",
                       AdaptConfig(leakage_per_s=0.5, on_saturation="freeze",
                                   hold_after_clip_s=0.005)),
    "limits-met": (LARGE, "theorem1_friction", AdaptConfig()),
    "guard": (ALL, "theorem1_friction", AdaptConfig(max_condition=1.29)),
    "nominal": (ALL, "nominal_friction", AdaptConfig()),
}


def _step_pair(fr: FrictionTerms, name: str, adapt: AdaptConfig, steps: int = 400
               ) -> tuple[int, int, int]:
    """Both steps from the same state on random poses and references; returns the counts
    of clipped, infeasible and held cycles (for the cases to show their branch ran)."""
    fast = make_law(name, *ARGS, friction=fr, adapt=adapt)
    slow = make_law(name, *ARGS, friction=fr, adapt=adapt, fast=False)
    assert type(fast) is Theorem1FastFriction and type(slow) is not Theorem1FastFriction
    assert fast.adaptive == slow.adaptive == (name == "theorem1_friction")
    rng = np.random.default_rng(7)
    x = (1.0, 0.8)
    meas = Measurement(0.0, x, tuple(ROBOT.actuator_positions(np.array(x), TRUE)))
    ref = Reference(x, (0.0, 0.0), (0.0, 0.0))
    st = slow.init_state(0.0, 1e-3, meas, ref)
    fast.init_state(0.0, 1e-3, meas, ref)
    clipped = infeasible = held = rounding = 0
    for k in range(steps):
        t = k * 1e-3
        x = (rng.uniform(0.7, 1.3), rng.uniform(0.6, 1.0))
        q = tuple(ROBOT.actuator_positions(np.array(x), TRUE))
        ref = Reference(tuple(np.array(x) + rng.normal(0.0, 0.01, 2)),
                        tuple(rng.normal(0.0, 0.3, 2)), tuple(rng.normal(0.0, 0.5, 2)))
        meas = Measurement(t, x, q)
        c1, s1 = slow.update(t, 1e-3, meas, ref, st)
        c2, s2 = fast.update(t, 1e-3, meas, ref, st)
        np.testing.assert_allclose(c2.u, c1.u, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(c2.nu, c1.nu, rtol=1e-12, atol=1e-12)
        assert c2.feasible == c1.feasible, k
        if c2.saturated != c1.saturated:
            # an effort the distribution put on a limit, one rounding above it in one
            # step and not in the other (their inverses differ in the last bits): no other
            # difference may count a clip
            assert min(abs(v - b) for v in c1.u for b in (*EFFORT.limit_lo, *EFFORT.limit_hi)
                       ) < 1e-9, (k, c1.u, c2.u)
            rounding += 1
            st = s1
            continue
        for field in ("qc", "theta_k", "theta_m", "theta_f", "fr_aux"):
            a, b = getattr(s2, field), getattr(s1, field)
            assert len(a) == len(b), field
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12, err_msg=field)
        assert (s2.saturations, s2.infeasible, s2.hold_until_s) == (
            s1.saturations, s1.infeasible, s1.hold_until_s)
        clipped += c1.saturated > 0
        infeasible += not c1.feasible
        held += s1.theta_f == st.theta_f
        st = s1  # the next cycle from the reference's state: no drift between the two
    assert rounding <= steps // 20, rounding
    return clipped, infeasible, held


@pytest.mark.parametrize("case", list(CASES))
def test_the_scalar_friction_step_equals_the_numpy_step(case: str) -> None:
    fr, name, adapt = CASES[case]
    clipped, infeasible, held = _step_pair(fr, name, adapt)
    if case == "limits-met":
        assert clipped > 10, clipped  # the redistribution within the shifted bounds ran
    elif case == "guard":
        assert infeasible > 10 and held > 10, (infeasible, held)
    elif case == "nominal":
        assert held == 400  # no estimate moves
    elif case == "leakage-freeze":
        assert held > 0
    else:
        assert held < 400


def test_the_least_squares_eigenvalue_clip_is_the_eigen_decomposition() -> None:
    """clip_eigenvalues2 (scalars) = eigh, clip, rebuild, on random symmetric matrices,
    including equal eigenvalues (a multiple of I)."""
    rng = np.random.default_rng(2)
    mats = [rng.normal(0.0, 2.0, (2, 2)) for _ in range(300)] + [np.eye(2) * 3.0, np.eye(2) * 0.1]
    for a in mats:
        q = 0.5 * (a + a.T)
        w, vec = np.linalg.eigh(q)
        want = vec @ np.diag(np.clip(w, 0.3, 2.5)) @ vec.T
        got = clip_eigenvalues2(q[0, 0], q[0, 1], q[1, 1], 0.3, 2.5)
        np.testing.assert_allclose(got, (want[0, 0], want[0, 1], want[1, 1]), atol=1e-12)


def test_routing_of_the_friction_laws() -> None:
    """The Kamal-ol-molk's theorem1 and nominal with a term on take the scalar step;
    remark1 and fast=False the generic one; the scalar step without a term is refused."""
    assert type(make_law("theorem1", *ARGS, friction=ALL)) is Theorem1FastFriction
    assert type(make_law("theorem1", *ARGS, friction=ALL, fast=False)) is Theorem1
    assert type(make_law("theorem1", *ARGS)) is Theorem1Fast
    assert type(make_law("remark1_friction", *ARGS, friction=ALL)).__name__ == "Remark1"
    with pytest.raises(ValueError, match="needs a friction term on"):
        Theorem1FastFriction(*ARGS)
    with pytest.raises(ValueError, match="Theorem1Fast has no friction terms"):
        Theorem1Fast(*ARGS, friction=ALL)


@pytest.mark.slow
@pytest.mark.parametrize("sets", [
    ["plant.drive_coulomb=2", "plant.drive_viscous=5"],
    ["plant.drive_coulomb=2", "plant.static_friction=0.5", "friction.static=true",
     "friction.inertia=true", "adaptation.leakage_per_s=0.1"],
], ids=["kamal-defaults", "all-terms"])
def test_in_closed_loop_the_two_steps_agree_every_cycle(tmp_path: Path, sets: list[str]
                                                         ) -> None:
    """2 s of the Kamal-ol-molk as built with drive friction under the numpy law, the
    scalar step called beside it on each cycle's measurement and state: the same command
    to 1e-9 N, the same clipped and infeasible cycles, holds and estimates, every cycle.

    (Two separate runs, one per step, drift apart: a difference in the last bits of one
    command moves the plant's stick-slip at a velocity reversal, and the runs' RMS then
    differ by up to 0.5 % after 2 s, as two runs with a different rounding anywhere
    would. Comparing on the same inputs leaves no such drift.)"""
    from paradapt.experiment import build, run_built
    from paradapt.scenario import load_scenario

    b = build(load_scenario(overrides=[*sets, "controller=theorem1_friction",
                                       "duration_s=2"]))
    fast = b.law
    assert type(fast) is Theorem1FastFriction
    slow = make_law("theorem1_friction", b.robot, fast.gains, fast.effort, fast.theta_k0,
                    fast.theta_m0, fast.box_k, fast.box_m, fast=False, adapt=fast.adapt,
                    theta_k_nom=fast.theta_k_nom, theta_m_nom=fast.theta_m_nom,
                    friction=fast.friction)
    assert type(slow) is Theorem1
    slow_init, slow_update = slow.init_state, slow.update
    cycles, worst = [0], [0.0]

    def init_state(*args):  # noqa: ANN002, ANN202
        fast.init_state(*args)
        return slow_init(*args)

    def update(t, dt, meas, ref, state):  # noqa: ANN001, ANN202
        c1, s1 = slow_update(t, dt, meas, ref, state)
        c2, s2 = fast.update(t, dt, meas, ref, state)
        worst[0] = max(worst[0], float(np.max(np.abs(np.subtract(c1.u, c2.u)))))
        assert (c2.saturated, c2.feasible) == (c1.saturated, c1.feasible), t
        assert s2.hold_until_s == s1.hold_until_s, t
        for field in ("theta_k", "theta_m", "theta_f", "fr_aux"):
            np.testing.assert_allclose(getattr(s2, field), getattr(s1, field), rtol=1e-9,
                                       atol=1e-12, err_msg=f"{field} at t={t}")
        cycles[0] += 1
        return c1, s1

    slow.init_state, slow.update = init_state, update  # type: ignore[method-assign]
    b.law = slow
    summary = run_built(b, tmp_path / "run")
    assert summary["faults"] == []
    assert cycles[0] == 2000 and worst[0] < 1e-9, (cycles, worst)
    fr = summary["friction"]["estimates"]
    assert any(abs(v) > 0.1 for v in fr.values()), fr  # the estimates learnt
