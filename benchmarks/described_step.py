"""One Theorem-1 step on the 8-cable spatial example (n = 6, m = 8, 24 anchor and 10
dynamic parameters adapted): the arranged step ``paradapt run`` uses
(:class:`control.described_step.DescribedTheorem1`: one compiled call with numba, else
its numpy arrangement, which is timed too) against the plain-numpy baseline of the same
step (:class:`control.laws.Theorem1`: regressor tensors Y0, Y_k built, tensordot and
einsum), on the same inputs in the same run, plus the pure-Python reference time
(:mod:`benchmarks._reference`) so that figures from different machines compare.
Target: median ≤ 100 µs (≥ 90 % of a 1 kHz period left).
"""

from __future__ import annotations

from importlib import resources

import numpy as np

from benchmarks._reference import pure_python_reference_s
from benchmarks.control_step import _time
from control.types import Measurement, Reference

TOP_LEVEL = False


def run(quick: bool = False) -> dict[str, object]:
    from control import described_kernels as dk
    from control.described_step import DescribedTheorem1
    from control.laws import Theorem1
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario

    path = str(resources.files("paradapt") / "robots" / "spatial8.yaml")
    b = build(load_scenario(robot=path, overrides=["duration_s=1.0"]))
    fast = b.law
    base = Theorem1(fast.robot, fast.gains, fast.effort, fast.theta_k0, fast.theta_m0,
                    fast.box_k, fast.box_m)
    old = dk.use_compiled(False)
    try:
        arranged = DescribedTheorem1(fast.robot, fast.gains, fast.effort, fast.theta_k0,
                                     fast.theta_m0, fast.box_k, fast.box_m, adapt=fast.adapt,
                                     theta_k_nom=fast.theta_k_nom, theta_m_nom=fast.theta_m_nom)
    finally:
        dk.use_compiled(old)
    x = np.asarray(b.x_home) + np.array([0.004, -0.003, 0.002, 0.01, -0.01, 0.005])
    q = b.robot.actuator_positions(x, b.true)
    meas = Measurement(0.0, tuple(x), tuple(q))
    ref = Reference(*(np.asarray(v[5]) for v in b.ref))
    st = fast.init_state(0.0, b.period_s, meas, ref)
    base.init_state(0.0, b.period_s, meas, ref)
    arranged.init_state(0.0, b.period_s, meas, ref)
    reps = 1000 if quick else 10000
    for law in (fast, arranged, base):
        _time(law, meas, ref, st, b.period_s, 100)
    tf = _time(fast, meas, ref, st, b.period_s, reps)
    ta = _time(arranged, meas, ref, st, b.period_s, max(reps // 4, 250))
    tb = _time(base, meas, ref, st, b.period_s, max(reps // 4, 250))
    return {
        "robot": "spatial8 (n=6, m=8, 34 parameters)",
        "compiled": getattr(fast, "_kernel", None) is not None,
        "median_us": float(np.median(tf)),
        "p99_us": float(np.percentile(tf, 99)),
        "numpy_arranged_median_us": float(np.median(ta)),
        "numpy_arranged_p99_us": float(np.percentile(ta, 99)),
        "baseline_numpy_median_us": float(np.median(tb)),
        "baseline_numpy_p99_us": float(np.percentile(tb, 99)),
        "speedup": float(np.median(tb) / np.median(tf)),
        "period_free_fraction": float(1.0 - np.median(tf) * 1e-6 / b.period_s),
        "pure_python_reference_s": pure_python_reference_s(),
        "samples": int(reps),
    }
