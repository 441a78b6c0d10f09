"""One Theorem-1 step for the ARAS-Diamond (38 dynamic parameters, measurement in, torques out).

Three variants of the same law on the same inputs, in the same run:

* ``median_us`` — the step ``paradapt run`` uses (the Y_m regressor by the numba kernel
  when numba is installed; ``compiled`` says whether it was);
* ``scalar_median_us`` — the same law with the float-arithmetic Python regressor (the path
  without numba, and the one before the kernels existed);
* ``baseline_median_us`` — the plain-numpy baseline: the regressor by the link-frame numpy
  path (``ArasDiamond._dyn_regressor_matrix``: matmul/einsum over the four links).

``speedup`` = baseline / fast, ``speedup_vs_scalar`` = scalar / fast (ratios of medians).
"""

from __future__ import annotations

import numpy as np

from benchmarks.control_step import _time
from control.types import Measurement, Reference

TOP_LEVEL = False


def run(quick: bool = False) -> dict[str, float | bool]:
    from control.laws import make_law
    from control.robots import diamond as dia
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario

    b = build(load_scenario("diamond"))
    law = b.law

    class _Scalar(dia.ArasDiamond):
        def dyn_regressor(self, x, xdot, xi1, xi2):  # noqa: ANN001, ANN201
            g = tuple(float(v) for v in self.gravity)
            return np.array(dia._scalar_regressor(dia.ALPHA_RAD, g, (float(x[0]), float(x[1])),  # type: ignore[arg-type]
                                                  (float(xdot[0]), float(xdot[1])),
                                                  (float(xi1[0]), float(xi1[1])),
                                                  (float(xi2[0]), float(xi2[1]))))

    class _Numpy(dia.ArasDiamond):
        def dyn_regressor(self, x, xdot, xi1, xi2):  # noqa: ANN001, ANN201
            return self._dyn_regressor_matrix(x, xdot, xi1, xi2)

    def variant(robot: dia.ArasDiamond):  # noqa: ANN202
        return make_law("theorem1", robot, law.gains, law.effort, law.theta_k0, law.theta_m0,
                        law.box_k, law.box_m)

    scalar, numpy_law = variant(_Scalar()), variant(_Numpy())
    i = 500
    x = np.array(b.ref[0][i]) + 1e-4
    q = b.robot.actuator_positions(x, b.true)
    meas = Measurement(0.0, tuple(x), tuple(q))
    ref = Reference(*(tuple(v[i]) for v in b.ref))
    st = law.init_state(0.0, b.period_s, meas, ref)
    for lw in (scalar, numpy_law):
        lw.init_state(0.0, b.period_s, meas, ref)
    c_fast = law.update(0.0, b.period_s, meas, ref, st)[0]
    c_base = numpy_law.update(0.0, b.period_s, meas, ref, st)[0]
    reps = 1000 if quick else 10000
    for lw in (law, scalar, numpy_law):
        _time(lw, meas, ref, st, b.period_s, 100)
    tf = _time(law, meas, ref, st, b.period_s, reps)
    ts = _time(scalar, meas, ref, st, b.period_s, max(reps // 4, 250))
    tb = _time(numpy_law, meas, ref, st, b.period_s, max(reps // 4, 250))
    return {
        "compiled": dia.compiled_kernels() is not None,
        "median_us": float(np.median(tf)),
        "p99_us": float(np.percentile(tf, 99)),
        "scalar_median_us": float(np.median(ts)),
        "baseline_median_us": float(np.median(tb)),
        "speedup": float(np.median(tb) / np.median(tf)),
        "speedup_vs_scalar": float(np.median(ts) / np.median(tf)),
        "max_torque_difference_nm": float(np.max(np.abs(np.asarray(c_fast.u) - np.asarray(c_base.u)))),
        "samples": int(reps),
    }
