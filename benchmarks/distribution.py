"""Tension distribution for m − n ≥ 1: why control/distribution.py's method.

Over random poses inside the workspace box of each example robot (planar4: r = 1;
spatial8: r = 2; and a random 6 × 10 (r = 4) problem set), with wrenches drawn around
the static load (gravity ± a random wrench, some beyond what the cables can hold), it
measures for each method the *coverage* — of the wrenches scipy's LP (HiGHS) finds
feasible, the fraction for which the method returns tensions in limits meeting Ĵᵀu = w
to 1e-6 — and the time per call (median, p99):

* ``exact``: :func:`control.distribution.distribute_wrench` (closed form, then the exact
  active-set enumeration), the project's choice;
* ``pott_improved``: Pott's closed form with the improved fallback (fix the worst cable
  at its bound, redistribute);
* ``closed_form``: Pott's closed form alone (no fallback);
* ``scipy_slsqp``: the same QP with scipy's SLSQP (a general solver, for time).
"""

from __future__ import annotations

import time
from importlib import resources

import numpy as np

from control.distribution import TOL, closed_form, distribute_wrench, pott_improved

TOP_LEVEL = False


def _problems(quick: bool) -> dict[str, list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]]:
    from paradapt.robotfile import load_robot

    out: dict[str, list] = {}
    rng = np.random.default_rng(0)
    count = 150 if quick else 600
    for name in ("planar4", "spatial8"):
        robot = load_robot(str(resources.files("paradapt") / "robots" / f"{name}.yaml"))
        p = robot.true_parameters()
        lo, hi = (np.asarray(v) for v in robot.sample_box)
        items = []
        zero = np.zeros(robot.n)
        for _ in range(count):
            x = lo + (hi - lo) * rng.uniform(0.05, 0.95, robot.n)
            a = robot.wrench_matrix(x, p)
            g = robot.dyn_regressor(x, zero, zero, zero) @ p.dyn
            scale = float(np.max(robot.effort_max)) * rng.uniform(0.05, 1.5)
            w = g + rng.normal(size=robot.n) * scale * np.r_[[1.0] * robot.d,
                                                            [0.1] * (robot.n - robot.d)]
            items.append((a, w, robot.effort_min.astype(float), robot.effort_max.astype(float)))
        out[name] = items
    items = []
    for _ in range(count // 2):
        a = rng.normal(size=(6, 10))
        w = a @ rng.uniform(0, 100, 10) + rng.normal(size=6) * rng.uniform(0, 200)
        items.append((a, w, np.zeros(10), np.full(10, 100.0)))
    out["random_6x10"] = items
    return out


def _ok(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray, u: np.ndarray) -> bool:
    return bool(np.all(u >= lo - TOL) and np.all(u <= hi + TOL)
                and np.allclose(a @ u, w, atol=1e-6 * max(1.0, float(np.abs(w).max()))))


def _slsqp(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    from scipy.optimize import minimize

    up = lo + 0.5 * (hi - lo)
    res = minimize(lambda v: float((v - up) @ (v - up)), np.clip(closed_form(a, w, up), lo, hi),
                   jac=lambda v: 2 * (v - up), method="SLSQP",
                   constraints=[{"type": "eq", "fun": lambda v: a @ v - w, "jac": lambda v: a}],
                   bounds=list(zip(lo, hi, strict=True)))
    return np.asarray(res.x)


def run(quick: bool = False) -> dict[str, object]:
    from control.distribution import feasible_lp

    methods = {
        "exact": lambda a, w, lo, hi: distribute_wrench(a, w, lo, hi, 0.5)[0],
        "pott_improved": lambda a, w, lo, hi: pott_improved(a, w, lo, hi)[0],
        "closed_form": lambda a, w, lo, hi: closed_form(a, w, lo + 0.5 * (hi - lo)),
        "scipy_slsqp": _slsqp,
    }
    report: dict[str, object] = {}
    for set_name, items in _problems(quick).items():
        truth = [feasible_lp(*it) for it in items]
        nfeas = int(sum(truth))
        sec: dict[str, object] = {"problems": len(items), "lp_feasible": nfeas}
        for mname, fn in methods.items():
            times = []
            covered = 0
            false_ok = 0
            for it, feas in zip(items, truth, strict=True):
                t0 = time.perf_counter_ns()
                u = fn(*it)
                times.append((time.perf_counter_ns() - t0) / 1e3)
                ok = _ok(*it, u)
                covered += int(ok and feas)
                false_ok += int(ok and not feas)
            t = np.asarray(times)
            sec[mname] = {"coverage": covered / max(nfeas, 1), "median_us": float(np.median(t)),
                          "p99_us": float(np.percentile(t, 99)), "claims_infeasible_ok": false_ok}
        report[set_name] = sec
    return report
