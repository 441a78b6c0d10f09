"""The conditioning guard and the adaptation hold: one definition for every Theorem-1 step.

Every implementation of the law (the generic numpy step of :mod:`control.laws` and the
laws built on it, the scalar 1 kHz step :class:`control.laws.Theorem1Fast`, the described
robots' arranged step :mod:`control.described_step`, and the compiled kernels of
:mod:`control.described_kernels` and :mod:`control.robots.diamond`) computes cond(Ĵᵀ) its
own way — an SVD, the closed form from Ĵᵀ Ĵᵀᵀ, the 2 × 2 closed form, a Jacobi
eigen-decomposition — and then hands the number to :func:`condition_guard`, which alone
decides what is reported and whether the inverse may be formed. The compiled kernels call
the same function compiled by numba (:func:`control.jit.rebind`), so there is one source.

What a guarded cycle does is the same everywhere (tests hold every implementation to it):
no inverse, the lowest-magnitude admissible effort, ``feasible = False`` (so the
infeasible-cycle count and the supervisor's sustained-infeasibility and -clipping stops
see it), no adaptation, and — with ``on_saturation: freeze`` — the hold of
:func:`adaptation_hold` starts, exactly as after a clipped cycle.
"""

from __future__ import annotations

import math

#: a condition number above this is reported as inf ("singular"): the scalar path computes
#: it from Ĵᵀ Ĵᵀᵀ, whose rounding cannot resolve more than about 1/√ε, so every path agrees
SINGULAR_CONDITION = 1e7


def condition_guard(cond: float, max_condition: float) -> tuple[float, bool]:
    """(the condition number to report, whether the law may invert Ĵᵀ this cycle).

    ``cond`` is cond(Ĵᵀ) as the implementation computed it (inf or NaN when it could not:
    a zero determinant, a non-finite Ĵᵀ). Above :data:`SINGULAR_CONDITION`, or NaN, it
    is reported as inf and never inverted; otherwise the inverse is allowed at or below
    ``max_condition``
    (``adaptation``'s copy of ``safety.max_condition``). Pure scalar arithmetic, so numba
    compiles the same function for the kernels.
    """
    if not cond <= SINGULAR_CONDITION:  # also NaN
        return math.inf, False  # singular: never inverted, whatever the limit (even inf)
    return cond, cond <= max_condition


def adaptation_hold(t: float, clipped_or_infeasible: bool, until: float, freeze: bool,
                    hold_s: float) -> tuple[bool, float]:
    """(hold the estimates this cycle?, the new end of the hold, s).

    With ``freeze`` a clipped, infeasible or guarded cycle holds the estimates and starts a
    hold of ``hold_s`` (``adaptation.hold_after_clip_s``); a later cycle is held while
    ``t`` < the end. With ``integrate`` nothing is held and the end is left as it was.
    """
    if not freeze:
        return False, until
    if clipped_or_infeasible:
        return True, t + hold_s
    return t < until, until
