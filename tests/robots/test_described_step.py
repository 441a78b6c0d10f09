"""The arranged Theorem-1 step for described robots equals the generic numpy step
(control.laws.Theorem1) to 1e-9 over a sequence of steps, both adaptations included."""

from __future__ import annotations

import numpy as np
import pytest

from control.described_step import DescribedTheorem1
from control.laws import Theorem1
from control.types import Measurement, Reference
from paradapt.experiment import build
from paradapt.scenario import load_scenario
from tests.robots.conftest import EXAMPLES


@pytest.mark.parametrize("name", ["planar4", "spatial8", "kamal_ol_molk"])
def test_arranged_step_equals_generic_step(name: str) -> None:
    b = build(load_scenario(robot=str(EXAMPLES / f"{name}.yaml"), overrides=["duration_s=1"]))
    fast = b.law
    assert isinstance(fast, DescribedTheorem1)
    base = Theorem1(fast.robot, fast.gains, fast.effort, fast.theta_k0, fast.theta_m0,
                    fast.box_k, fast.box_m)
    rng = np.random.default_rng(0)
    x0 = np.asarray(b.x_home)
    q0 = b.robot.actuator_positions(x0, b.true)
    meas = Measurement(0.0, tuple(x0), tuple(q0))
    ref = Reference(*(np.asarray(v[0]) for v in b.ref))
    sf = fast.init_state(0.0, b.period_s, meas, ref)
    sb = base.init_state(0.0, b.period_s, meas, ref)
    for k in range(50):
        x = x0 + rng.normal(scale=2e-3, size=b.robot.n)
        q = b.robot.actuator_positions(x, b.true)
        meas = Measurement(k * b.period_s, tuple(x), tuple(q))
        ref = Reference(*(np.asarray(v[k]) for v in b.ref))
        cf, sf = fast.update(meas.t, b.period_s, meas, ref, sf)
        cb, sb = base.update(meas.t, b.period_s, meas, ref, sb)
        np.testing.assert_allclose(cf.u, cb.u, rtol=0, atol=1e-9)
        assert cf.feasible == cb.feasible
        np.testing.assert_allclose(sf.theta_k, sb.theta_k, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sf.theta_m, sb.theta_m, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sf.qc, sb.qc, rtol=0, atol=1e-12)
    assert not np.allclose(sf.theta_k, fast.theta_k0)  # the kinematic estimates moved


def _numpy_twin(law: DescribedTheorem1) -> DescribedTheorem1:
    """The same law with the compiled kernel switched off (the path without numba)."""
    from control import described_kernels as dk

    old = dk.use_compiled(False)
    try:
        twin = DescribedTheorem1(law.robot, law.gains, law.effort, law.theta_k0, law.theta_m0,
                                 law.box_k, law.box_m, adaptive=law.adaptive, adapt=law.adapt,
                                 theta_k_nom=law.theta_k_nom, theta_m_nom=law.theta_m_nom)
    finally:
        dk.use_compiled(old)
    assert twin._kernel is None  # noqa: SLF001
    return twin


@pytest.mark.parametrize("overrides", [
    [],  # the derived default: freeze with a 1 s hold, no leakage
    ["adaptation.leakage_per_s=0.5", "adaptation.on_saturation=integrate"],
    ["controller=nominal"],
])
def test_compiled_step_equals_numpy_step(overrides: list[str]) -> None:
    """Spatial example, numba kernel against the numpy arrangement: tensions to 1e-9 and
    estimates to 1e-12 over poses near home (the kernel's cycles) and far off (a large
    K2 X̃ pushes the closed form out of the limits, so the exact enumeration runs and some
    cycles are infeasible or clipped: the numpy fallback inside the compiled law)."""
    pytest.importorskip("numba")
    from control import described_kernels as dk

    b = build(load_scenario(robot=str(EXAMPLES / "spatial8.yaml"),
                            overrides=["duration_s=1", *overrides]))
    fast = b.law
    assert isinstance(fast, DescribedTheorem1) and fast._kernel is not None  # noqa: SLF001
    assert fast.adapt == b.law.adapt and fast.name == b.scenario.controller
    slow = _numpy_twin(fast)
    rng = np.random.default_rng(1)
    x0 = np.asarray(b.x_home)
    meas = Measurement(0.0, tuple(x0), tuple(b.robot.actuator_positions(x0, b.true)))
    ref = Reference(*(np.asarray(v[0]) for v in b.ref))
    sf = fast.init_state(0.0, b.period_s, meas, ref)
    ss = slow.init_state(0.0, b.period_s, meas, ref)
    kinds = set()
    for k in range(120):
        scale = 2e-3 if k % 3 else 0.08  # every third pose far off
        x = x0 + rng.normal(scale=scale, size=6)
        q = b.robot.actuator_positions(x, b.true)
        meas = Measurement(k * b.period_s, tuple(x), tuple(q))
        ref = Reference(*(np.asarray(v[k]) for v in b.ref))
        cf, sf = fast.update(meas.t, b.period_s, meas, ref, sf)
        cs, ss = slow.update(meas.t, b.period_s, meas, ref, ss)
        np.testing.assert_allclose(cf.u, cs.u, rtol=0, atol=1e-9)
        np.testing.assert_allclose(cf.nu, cs.nu, rtol=0, atol=1e-12)
        assert (cf.feasible, cf.saturated) == (cs.feasible, cs.saturated)
        assert cf.condition == pytest.approx(cs.condition, rel=1e-9)
        np.testing.assert_allclose(sf.theta_k, ss.theta_k, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sf.theta_m, ss.theta_m, rtol=0, atol=1e-12)
        np.testing.assert_allclose(sf.qc, ss.qc, rtol=0, atol=1e-12)
        assert (sf.saturations, sf.infeasible, sf.hold_until_s) == (
            ss.saturations, ss.infeasible, ss.hold_until_s)
        kinds.add((cf.feasible, cf.saturated > 0))
    assert (True, False) in kinds and len(kinds) > 1  # both kinds of cycle were met
    assert dk.DONE == 0


def test_described_law_keeps_the_scenario_adaptation_settings() -> None:
    """The arranged step is built with the scenario's adaptation settings (a hold after a
    clip, leakage, the conditioning limit), not the defaults of AdaptConfig."""
    b = build(load_scenario(robot=str(EXAMPLES / "planar4.yaml"),
                            overrides=["duration_s=1", "adaptation.leakage_per_s=0.25",
                                       "adaptation.hold_after_clip_s=0.5",
                                       "safety.max_condition=40"]))
    assert isinstance(b.law, DescribedTheorem1)
    assert (b.law.adapt.leakage_per_s, b.law.adapt.hold_after_clip_s,
            b.law.adapt.max_condition) == (0.25, 0.5, 40.0)


@pytest.mark.parametrize("robot", ["shipped", "asymmetric"])
def test_compiled_forward_dynamics_equals_the_numpy_path(robot: str) -> None:
    """The plant's Ẍ of a spatial described robot through the compiled kernel against the
    numpy path, over poses, rates and tensions far from home (the asymmetric variant has a
    centre of mass off p, inertia products and a tilted home: every term of M and of the
    bias counts): equal to 1e-12 relative; an external wrench takes the numpy path."""
    pytest.importorskip("numba")
    from control import described_kernels as dk
    from paradapt.robotfile import load_robot
    from tests.robots.conftest import SPATIAL8, asymmetric

    r = load_robot(SPATIAL8) if robot == "shipped" else asymmetric("xyz")
    params = r.true_parameters()
    home = np.array([*r.desc.home[:3], 0.0, 0.0, 0.0])
    rng = np.random.default_rng(3)
    was = dk.use_compiled(True)
    try:
        assert dk.compiled_kernels() is not None
        for _ in range(300):
            x = home + rng.normal(0.0, [0.1, 0.1, 0.1, 0.4, 0.4, 0.4])
            xd = rng.normal(0.0, 1.0, 6)
            u = rng.uniform(0.0, 300.0, r.m)
            dk.use_compiled(True)
            fast = r.forward_dynamics(x, xd, u, params)
            dk.use_compiled(False)
            slow = r.forward_dynamics(x, xd, u, params)
            assert np.allclose(fast, slow, rtol=1e-12, atol=1e-12 * np.max(np.abs(slow))), (
                fast, slow)
        dk.use_compiled(True)
        w = rng.normal(0.0, 5.0, 6)
        with_w = r.forward_dynamics(x, xd, u, params, w_ext=w)
        assert not np.allclose(with_w, r.forward_dynamics(x, xd, u, params))
    finally:
        dk.use_compiled(was)
