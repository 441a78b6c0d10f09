"""One Theorem-1 control step with the friction terms (``theorem1_friction``).

Compares the scalar step (:class:`control.laws.Theorem1FastFriction`, the one
``paradapt run --controller theorem1_friction`` uses for the Kamal-ol-molk) with the
generic numpy step it is written from (:class:`control.laws.Theorem1` with the same
:class:`control.friction.FrictionTerms`) on the same inputs, in the same run, with the
scenario's friction settings (drive terms, the gradient filter, the boost, the per-cable
least-squares gain) and, second, every term on (reflected inertia with its Jacobian-rate
difference, static friction); ``speedup`` is their ratio of medians.
"""

from __future__ import annotations

from benchmarks.control_step import compare

TOP_LEVEL = False


def _pair(sets: list[str], reps: int) -> dict[str, float]:
    from control.laws import Theorem1, make_law
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario

    b = build(load_scenario(overrides=["controller=theorem1_friction", *sets]))
    fast = b.law
    base = make_law("theorem1_friction", fast.robot, fast.gains, fast.effort, fast.theta_k0,
                    fast.theta_m0, fast.box_k, fast.box_m, fast=False, adapt=fast.adapt,
                    theta_k_nom=fast.theta_k_nom, theta_m_nom=fast.theta_m_nom,
                    friction=fast.friction)
    assert type(base) is Theorem1 and type(fast).__name__ == "Theorem1FastFriction"
    return compare(b, fast, base, reps)


def run(quick: bool = False) -> dict[str, dict[str, float]]:
    reps = 2000 if quick else 20000
    return {
        "scenario_terms": _pair([], reps),
        "every_term": _pair(["friction.inertia=true", "friction.static=true"], reps),
    }
