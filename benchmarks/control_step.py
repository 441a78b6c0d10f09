"""One Theorem-1 control step (measurement in, tensions out, adaptation included).

Compares the closed-form scalar step (:class:`control.laws.Theorem1Fast`, the one
``paradapt run`` uses for Kamal-ol-molk) with the generic numpy step
(:class:`control.laws.Theorem1`: ``np.linalg.pinv`` and an SVD null space) on the
same inputs, measured in the same run; ``speedup`` is their ratio of medians.
"""

from __future__ import annotations

import gc
import time

import numpy as np

from control.types import Measurement, Reference

TOP_LEVEL = False


def _time(law, meas, ref, state, dt, reps: int) -> np.ndarray:  # noqa: ANN001
    out = np.empty(reps)
    upd = law.update
    clock = time.perf_counter_ns
    gc.disable()
    try:
        for i in range(reps):
            t0 = clock()
            upd(0.0, dt, meas, ref, state)
            out[i] = clock() - t0
    finally:
        gc.enable()
    return out / 1e3


def run(quick: bool = False) -> dict[str, float]:
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario

    b = build(load_scenario())
    fast = b.law
    from control.laws import Theorem1

    base = Theorem1(fast.robot, fast.gains, fast.effort, fast.theta_k0, fast.theta_m0,
                    fast.box_k, fast.box_m)
    reps = 2000 if quick else 20000
    return compare(b, fast, base, reps)


def compare(b, fast, base, reps: int) -> dict[str, float]:  # noqa: ANN001
    """Both steps of the built scenario ``b`` timed on the same inputs (a pose near home,
    the sixth reference sample) after a warm-up: medians, p99s and their ratio."""
    x = np.array([1.01, 0.83])
    q = b.robot.actuator_positions(x, b.true)
    meas = Measurement(0.0, tuple(x), tuple(q))
    ref = Reference(*(tuple(v[5]) for v in b.ref))
    st = fast.init_state(0.0, b.period_s, meas, ref)
    base.init_state(0.0, b.period_s, meas, ref)
    state, dt = st, b.period_s
    _time(fast, meas, ref, state, dt, 200)
    _time(base, meas, ref, state, dt, 200)
    tf = _time(fast, meas, ref, state, dt, reps)
    tb = _time(base, meas, ref, state, dt, max(reps // 4, 500))
    return {
        "median_us": float(np.median(tf)),
        "p99_us": float(np.percentile(tf, 99)),
        "baseline_median_us": float(np.median(tb)),
        "baseline_p99_us": float(np.percentile(tb, 99)),
        "speedup": float(np.median(tb) / np.median(tf)),
        "samples": int(reps),
    }
