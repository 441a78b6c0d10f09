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
