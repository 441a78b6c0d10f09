"""Tension distribution (Remark 4) and the final saturation.

For m = n + 1 the null space of Ĵᵀ is one vector J̄ and the free input ℵ is a
scalar. Inside the wrench-closure workspace all elements of J̄ have the same sign;
we orient J̄ so that they are positive (then larger ℵ means more internal force).
Each actuator gives an interval for ℵ from u_min ≤ u0 + J̄ ℵ ≤ u_max (28); the
feasible set is [ℵ_m, ℵ_M] with ℵ_m the largest lower bound and ℵ_M the smallest
upper bound, and (29) picks ℵ = (μ1 ℵ_m + μ2 ℵ_M) / (μ1 + μ2). μ1 ≫ μ2 keeps the
cables near u_min (small internal force, which limits the leak J̃ᵀ J̄ ℵ of a wrong
kinematic model into the task space, docs/paper/equations.md); μ1 = μ2 centres the tension.

When no ℵ meets every bound (infeasible wrench), ℵ = ℵ_m is used: every cable stays
at or above u_min (slack cables are the worse failure) and the final saturation
clips what exceeds the drive limit; the caller is told through ``feasible=False``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def distribute(
    u0: Sequence[float],
    null: Sequence[float],
    u_min: float,
    u_max: float,
    mu1: float,
    mu2: float,
) -> tuple[list[float], float, bool]:
    """Add the internal force J̄ ℵ of Remark 4 to the particular solution u0.

    Args:
        u0: particular solution 𝒥̂ w, one entry per actuator (N).
        null: the null vector J̄ of Ĵᵀ (any scale; orientation is fixed here).
        u_min, u_max: tension bounds for the distribution (N), 0 ≤ u_min < u_max.
        mu1, mu2: weights of (29), both > 0.

    Returns:
        (u, aleph, feasible): u = u0 + J̄ ℵ with J̄ oriented to sum > 0.
    """
    s = sum(null)
    sign = 1.0 if s >= 0.0 else -1.0
    lo = -math.inf
    hi = math.inf
    feasible = True
    for u0i, ni in zip(u0, null, strict=True):
        ni *= sign
        if ni > 1e-12:
            a = (u_min - u0i) / ni
            b = (u_max - u0i) / ni
        elif ni < -1e-12:
            a = (u_max - u0i) / ni
            b = (u_min - u0i) / ni
        else:
            if not (u_min <= u0i <= u_max):
                feasible = False
            continue
        if a > lo:
            lo = a
        if b < hi:
            hi = b
    if lo > hi or not math.isfinite(lo) or not math.isfinite(hi):
        feasible = False
        aleph = lo if math.isfinite(lo) else 0.0
    else:
        aleph = (mu1 * lo + mu2 * hi) / (mu1 + mu2)
    u = [u0i + sign * ni * aleph for u0i, ni in zip(u0, null, strict=True)]
    return u, sign * aleph, feasible


def saturate(u: Sequence[float], lo: Sequence[float], hi: Sequence[float]) -> tuple[list[float], int]:
    """Clip each effort into [lo_i, hi_i]; NaN becomes lo_i. Returns (u, number clipped)."""
    out: list[float] = []
    count = 0
    for ui, a, b in zip(u, lo, hi, strict=True):
        if not (ui >= a):  # also catches NaN
            out.append(a)
            count += 1
        elif ui > b:
            out.append(b)
            count += 1
        else:
            out.append(ui)
    return out, count


def distribute3(u00: float, u01: float, u02: float, n0: float, n1: float, n2: float,
                u_min: float, u_max: float, mu1: float,
                mu2: float) -> tuple[float, float, float, bool]:
    """:func:`distribute` for three actuators on scalars, unrolled (the 1 kHz path of
    :class:`control.laws.Theorem1Fast`): the same operations in the same order, so the
    same bits. Returns (u1, u2, u3, feasible)."""
    sign = 1.0 if n0 + n1 + n2 >= 0.0 else -1.0
    lo = -math.inf
    hi = math.inf
    feasible = True
    for u0i, ni in ((u00, n0 * sign), (u01, n1 * sign), (u02, n2 * sign)):
        if ni > 1e-12:
            a = (u_min - u0i) / ni
            b = (u_max - u0i) / ni
        elif ni < -1e-12:
            a = (u_max - u0i) / ni
            b = (u_min - u0i) / ni
        else:
            if not (u_min <= u0i <= u_max):
                feasible = False
            continue
        if a > lo:
            lo = a
        if b < hi:
            hi = b
    if lo > hi or not (-math.inf < lo < math.inf and -math.inf < hi < math.inf):
        feasible = False
        aleph = lo if -math.inf < lo < math.inf else 0.0
    else:
        aleph = (mu1 * lo + mu2 * hi) / (mu1 + mu2)
    return (u00 + sign * n0 * aleph, u01 + sign * n1 * aleph, u02 + sign * n2 * aleph,
            feasible)
