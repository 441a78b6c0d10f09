"""One conditioning guard (control.guard) for every implementation of the law.

Each implementation computes cond(Ĵᵀ) its own way and hands it to
:func:`control.guard.condition_guard`. With the limit set just above 1 every ordinary pose
is "ill-conditioned", so each implementation must do what a guarded cycle does: the
lowest admissible effort, feasible = False, no adaptation (under both ``freeze`` and
``integrate``), the infeasible count up by one, the hold of ``adaptation_hold`` started
(``freeze``), and the condition reported equal to the guard's value for the SVD ratio of
the same Ĵᵀ. Removing the guard from any one implementation makes its case here fail
(the same step without the guard commands a different, feasible effort: checked below).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from control.guard import SINGULAR_CONDITION, adaptation_hold, condition_guard
from control.laws import AdaptConfig, Law, LawState, Remark1, Theorem1, Theorem1Fast, Theorem1FastFriction
from control.types import Measurement, Reference
from paradapt.experiment import build
from paradapt.scenario import load_scenario
from tests.robots.conftest import EXAMPLES

LIMIT = 1.01  # every pose used here has cond(Ĵᵀ) > 1.06
T = 0.3  # s, the time of the guarded step
HOLD_S = 1.0


@functools.cache
def _built(robot: str) -> Any:
    return build(load_scenario(robot=robot, overrides=["duration_s=1"]))


def _args(law: Law) -> tuple:
    return (law.robot, law.gains, law.effort, law.theta_k0, law.theta_m0, law.box_k, law.box_m)


def _generic(robot: str) -> Callable[[AdaptConfig], Law]:
    return lambda ad: Theorem1(*_args(_built(robot).law), adapt=ad)


def _remark1(ad: AdaptConfig) -> Law:
    return Remark1(*_args(_built("kamal").law), adapt=ad)


def _kamal_fast(ad: AdaptConfig) -> Law:
    return Theorem1Fast(*_args(_built("kamal").law), adapt=ad)


def _kamal_fast_friction(ad: AdaptConfig) -> Law:
    from control.friction import FrictionTerms

    m = 3
    fr = FrictionTerms(m=m, n=2, drive=True, inertia=True, static=True, width=2e-3,
                       static_width=2e-3, rate="desired", theta0=(0.5,) * 11,
                       lo=(0.0,) * 11, hi=(10.0,) * 11, gain=(10.0,) * 11)
    return Theorem1FastFriction(*_args(_built("kamal").law), adapt=ad, friction=fr)


def _described(name: str, compiled: bool) -> Callable[[AdaptConfig], Law]:
    def make(ad: AdaptConfig) -> Law:
        from control import described_kernels as dk
        from control.described_step import DescribedTheorem1

        law = _built(str(EXAMPLES / f"{name}.yaml")).law
        old = dk.use_compiled(compiled)
        try:
            out = DescribedTheorem1(*_args(law), adapt=ad, theta_k_nom=law.theta_k_nom,
                                    theta_m_nom=law.theta_m_nom)
        finally:
            dk.use_compiled(old)
        assert (out._kernel is not None) == compiled  # noqa: SLF001
        return out
    return make


def _diamond_compiled(ad: AdaptConfig) -> Law:
    from control.robots.diamond import fast_theorem1

    law = fast_theorem1(Theorem1(*_args(_built("diamond").law), adapt=ad))
    assert type(law).__name__ == "DiamondTheorem1"
    return law


IMPLEMENTATIONS: dict[str, tuple[str, Callable[[AdaptConfig], Law], bool]] = {
    # name: (robot, factory, needs numba)
    "generic numpy (Law._effort), Kamal-ol-molk": ("kamal", _generic("kamal"), False),
    "generic numpy, ARAS-Diamond": ("diamond", _generic("diamond"), False),
    "Remark 1 (Law._effort)": ("kamal", _remark1, False),
    "Theorem1Fast (scalar 1 kHz)": ("kamal", _kamal_fast, False),
    "Theorem1FastFriction (scalar 1 kHz, friction terms)": ("kamal", _kamal_fast_friction,
                                                            False),
    "described numpy step, planar4": ("planar4", _described("planar4", False), False),
    "described numpy step, spatial8": ("spatial8", _described("spatial8", False), False),
    "described compiled kernel, spatial8": ("spatial8", _described("spatial8", True), True),
    "ARAS-Diamond compiled kernel": ("diamond", _diamond_compiled, True),
}


def _inputs(robot: str) -> tuple[Any, Measurement, Reference, float]:
    """A pose 2 mm (or 2 mrad) off home on every axis, measured exactly, the first
    reference, and the SVD ratio of the Ĵᵀ the law forms there (the robot's jt_terms)."""
    path = robot if robot in ("kamal", "diamond") else str(EXAMPLES / f"{robot}.yaml")
    b = _built(path)
    x = np.asarray(b.x_home, dtype=float) + 2e-3
    q = np.asarray(b.robot.actuator_positions(x, b.true), dtype=float)
    xdot = tuple(0.0 for _ in x)
    meas = Measurement(T, tuple(x.tolist()), tuple(q.tolist()), xdot)
    ref = Reference(*(np.asarray(v[0], dtype=float) for v in b.ref))
    y0, yk = b.robot.jt_terms(x, q)
    jt = y0 + np.tensordot(np.asarray(b.law.theta_k0), yk, axes=1)
    sv = np.linalg.svd(jt, compute_uv=False)
    return b, meas, ref, float(sv[0] / sv[-1])


def _step(law: Law, meas: Measurement, ref: Reference) -> tuple[Any, LawState, LawState]:
    st = law.init_state(T, 1e-3, meas, ref)
    st = st._replace(infeasible=3)
    cmd, new = law.update(T, 1e-3, meas, ref, st)
    return cmd, st, new


@pytest.mark.parametrize("mode", ["freeze", "integrate"])
@pytest.mark.parametrize("name", list(IMPLEMENTATIONS))
def test_every_implementation_applies_the_one_guard(name: str, mode: str) -> None:
    robot, factory, compiled = IMPLEMENTATIONS[name]
    if compiled:
        pytest.importorskip("numba")
    b, meas, ref, svd_cond = _inputs(robot)
    assert svd_cond > LIMIT
    ad = AdaptConfig(on_saturation=mode, hold_after_clip_s=HOLD_S, max_condition=LIMIT)
    law = factory(ad)
    cmd, st, new = _step(law, meas, ref)
    # the reported value is the guard's for this Ĵᵀ
    assert cmd.condition == pytest.approx(condition_guard(svd_cond, LIMIT)[0], rel=1e-7)
    # a guarded cycle: no inverse, the lowest admissible effort, reported infeasible
    np.testing.assert_array_equal(np.asarray(cmd.u, dtype=float), law._safe_u)  # noqa: SLF001
    assert (cmd.feasible, cmd.saturated) == (False, 0)
    assert new.infeasible == st.infeasible + 1 and new.saturations == st.saturations
    # no adaptation, whatever on_saturation says
    assert new.theta_k == st.theta_k and new.theta_m == st.theta_m
    assert new.theta_f == st.theta_f and new.fr_aux == st.fr_aux
    # with freeze the hold starts as after a clipped cycle; integrate leaves it
    assert new.hold_until_s == (T + HOLD_S if mode == "freeze" else -math.inf)
    # the same step with the guard not tripping commands another, feasible effort (so the
    # assertions above cannot pass without the guard)
    free = factory(dataclasses.replace(ad, max_condition=1e6))
    cmd2, st2, new2 = _step(free, meas, ref)
    assert cmd2.feasible and cmd2.condition == pytest.approx(cmd.condition, rel=1e-9)
    assert not np.allclose(np.asarray(cmd2.u, dtype=float), law._safe_u)  # noqa: SLF001
    if mode == "integrate":
        assert (new2.theta_m, new2.theta_k) != (st2.theta_m, st2.theta_k)  # it adapts


def test_condition_guard_reports_inf_above_the_singular_threshold_and_for_nan() -> None:
    assert condition_guard(12.0, 50.0) == (12.0, True)
    assert condition_guard(50.0, 50.0) == (50.0, True)
    assert condition_guard(50.5, 50.0) == (50.5, False)
    assert condition_guard(SINGULAR_CONDITION, math.inf) == (SINGULAR_CONDITION, True)
    for bad in (SINGULAR_CONDITION * 1.01, math.inf, math.nan):
        cond, ok = condition_guard(bad, math.inf)
        assert math.isinf(cond) and not ok  # singular: never inverted, even without a limit


def test_adaptation_hold() -> None:
    assert adaptation_hold(2.0, True, -math.inf, True, 1.0) == (True, 3.0)
    assert adaptation_hold(2.5, False, 3.0, True, 1.0) == (True, 3.0)
    assert adaptation_hold(3.0, False, 3.0, True, 1.0) == (False, 3.0)
    assert adaptation_hold(2.0, True, -math.inf, False, 1.0) == (False, -math.inf)


def test_compiled_guard_equals_the_python_guard_on_the_same_inputs() -> None:
    """The kernels call condition_guard compiled by numba: the compiled function gives the
    Python one's results, the threshold and NaN included."""
    pytest.importorskip("numba")
    from control.jit import njit

    jit = njit()
    if jit is None:
        pytest.skip("PARADAPT_NO_NUMBA is set: no compiled kernels in this process")
    compiled = jit(condition_guard)
    for cond in (1.0, 1.5, 50.0, 50.0000001, SINGULAR_CONDITION, SINGULAR_CONDITION * 1.0001,
                 math.inf, math.nan):
        for lim in (1.5, 50.0, math.inf):
            a, b = compiled(cond, lim), condition_guard(cond, lim)
            assert a[1] == b[1] and (a[0] == b[0] or (math.isinf(a[0]) and math.isinf(b[0])))


def test_the_message_tells_the_condition_from_its_limit() -> None:
    """1.50003 above a limit of 1.5 is printed with the digits that tell them apart."""
    from hal.supervisor import SafetyConfig, Supervisor

    sup = Supervisor(SafetyConfig((0.0,) * 2, (1.0,) * 2, (1.0,) * 2, (0.0,) * 2,
                                  max_condition=1.5))
    cmd = type("C", (), {"condition": 1.500031})()
    reason = sup.check_command(cmd)
    assert "cond(J^T) = 1.50003 above the limit 1.5 " in reason
    cmd.condition = 86.04
    assert "cond(J^T) = 86.04 above the limit 1.5 " in sup.check_command(cmd)
