"""Checker of the paper's conservative sufficient conditions for Theorem 1.

(15)  −κ_c κ_Ẋd + λ_min(K1) + f_v,min > 0
(59)  ρ < min{λ_min(M)/λ_max(M), λ_min(K2)/λ_max(M)}
(63)  ρ < (−κ_c κ_Ẋd + λ_min(K1) + f_v,min) / (κ_c √n + λ_max(M))
(64)  ε = 1/δ < c1 c3 / (c2 c4), with Q of (62) and c1…c4 as printed.

M's eigenvalue bounds and κ_c are taken over the estimates' projection box and the
trajectory's region by the robot's ``model_bounds``. The conditions are sufficient,
not necessary, and very conservative: a failed one says the proof does not cover
those gains, not that the loop is unstable.
"""

from __future__ import annotations

import math
from typing import Any


def check_conditions(*, K1: list[float], K2: list[float], rho: float, delta: float,
                     n: int, lambda_min_M: float, lambda_max_M: float, kappa_c: float,
                     kappa_xd: float, fv_min: float = 0.0, fv_max: float = 0.0) -> dict[str, Any]:
    """Evaluate (15), (59), (63), (64).

    Returns:
        {"(15)": {...}, "(59)": {...}, "(63)": {...}, "(64)": {...}, "summary": str}
        where each entry has ``satisfied``, ``value`` (the side that must be small or
        positive), ``bound`` and ``margin`` (bound − value; > 0 when satisfied).
    """
    k1min, k1max, k2min, k2max = min(K1), max(K1), min(K2), max(K2)
    lm, lM = lambda_min_M, lambda_max_M
    out: dict[str, Any] = {}

    def entry(value: float, bound: float, text: str) -> dict[str, Any]:
        return {"satisfied": bool(value < bound), "value": value, "bound": bound,
                "margin": bound - value, "condition": text}

    c15 = -kappa_c * kappa_xd + k1min + fv_min
    out["(15)"] = entry(0.0, c15, "0 < -kappa_c*kappa_xd + lambda_min(K1) + fv_min")
    b59 = min(lm / lM, k2min / lM)
    out["(59)"] = entry(rho, b59, "rho < min(lambda_min(M)/lambda_max(M), "
                                  "lambda_min(K2)/lambda_max(M))")
    b63 = c15 / (kappa_c * math.sqrt(n) + lM)
    out["(63)"] = entry(rho, b63, "rho < (-kappa_c*kappa_xd + lambda_min(K1) + fv_min)"
                                  "/(kappa_c*sqrt(n) + lambda_max(M))")
    q11 = rho * k2min
    q12 = -rho * kappa_c * kappa_xd - rho * fv_max / 2 - rho * k1max / 2
    q22 = c15 - rho * kappa_c * math.sqrt(n) - rho * lM
    tr, det = q11 + q22, q11 * q22 - q12 * q12
    c3 = tr / 2 - math.sqrt(max(tr * tr / 4 - det, 0.0))
    c1 = min((lm - rho * lM) / 2, (k2min - rho * lM) / 2)
    c2 = max((lM + rho * lM) / 2, (k2max + rho * lM) / 2)
    c4 = max((1 + rho) * lM + rho * kappa_c, k2max + rho * lM)
    eps_bound = c1 * c3 / (c2 * c4) if c1 > 0 and c3 > 0 else 0.0
    out["(64)"] = entry(1.0 / delta, eps_bound, "epsilon = 1/delta < c1*c3/(c2*c4)")
    out["(64)"]["Q_min_eigenvalue"] = c3
    failed = [k for k in ("(15)", "(59)", "(63)", "(64)") if not out[k]["satisfied"]]
    if not failed:
        out["summary"] = "satisfied"
    else:
        out["summary"] = "; ".join(
            f"{k} fails: {out[k]['value']:.4g} not below {out[k]['bound']:.4g} "
            f"(by {-out[k]['margin']:.4g})" for k in failed)
    return out


def adaptation_lag_condition(*, K1: list[float], rho: float, delta: float,
                             adaptation_gain: list[float]) -> dict[str, Any]:
    """A necessary condition on the adaptation gains, per task axis (not in the paper).

    Linearised at rest on one axis, a parameter error acts as a wrench error φ with
    dφ/dt = −k_a s, k_a = Σ_i γ_i (Y_k,i u)² + Σ_j Γ_j Y_m,j² (the regressor entries of
    that axis at the operating point), and the observer (8) gives ν = δ p/(p + δ) X̃.
    The loop m p² X̃ = −K1 ν − K2 X̃ − φ then has the characteristic polynomial
    m p⁴ + m δ p³ + (K1 δ + K2) p² + (K2 δ + k_a (δ + ρ)) p + k_a ρ δ, whose Routh array
    requires k_a < K1 δ² / (δ + ρ) — independent of the mass and of K2. Above it the
    estimates oscillate from one edge of their box to the other whatever the
    saturation handling: the observer's lag ε = 1/δ is too long for the adaptation, the
    effect (64) bounds conservatively.

    Returns:
        an entry like those of :func:`check_conditions`, ``value`` the largest
        k_a/bound ratio over the axes (must be below 1), plus ``per_axis`` details.
    """
    per_axis = []
    worst = 0.0
    for k1, ka in zip(K1, adaptation_gain, strict=True):
        bound = k1 * delta * delta / (delta + rho)
        ratio = ka / bound if bound > 0 else math.inf
        worst = max(worst, ratio)
        per_axis.append({"k_a": ka, "bound": bound, "ratio": ratio})
    return {"satisfied": bool(worst < 1.0), "value": worst, "bound": 1.0,
            "margin": 1.0 - worst, "per_axis": per_axis,
            "condition": "k_a < K1*delta^2/(delta+rho) per axis, k_a = sum gamma_i (Y_k,i u)^2 "
                         "+ sum Gamma_j Y_m,j^2 at the homing pose (necessary, linearised)"}
