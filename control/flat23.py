"""Closed-form pieces for n = 2 task coordinates and m = 3 actuators, on flat tuples.

Ĵᵀ is held as a row-major 6-tuple (a0 a1 a2 / a3 a4 a5). Shared by the 1 kHz
Theorem-1 step (:class:`control.laws.Theorem1Fast`) and the encoder propagation of
:class:`control.estimation.TaskEstimator`.
"""

from __future__ import annotations

from collections.abc import Sequence

from control.types import Vector


def jt_hat(y0: Sequence[float], yks: Sequence[Sequence[float]],
           theta_k: Vector) -> list[float]:
    """Ĵᵀ = Y0 + Σ θ̂_k,i Y_k,i as a flat row-major list of 6."""
    if len(theta_k) == 2:
        t1, t2 = theta_k
        k1, k2 = yks
        return [y0[j] + t1 * k1[j] + t2 * k2[j] for j in range(6)]
    a = list(y0)
    for th, yk in zip(theta_k, yks, strict=True):
        for j in range(6):
            a[j] += th * yk[j]
    return a


def gram(a: Sequence[float]) -> tuple[float, float, float]:
    """The entries (p00, p01, p11) of A Aᵀ (2 × 2, symmetric) for a flat 2 × 3 A."""
    a0, a1, a2, a3, a4, a5 = a
    return (a0 * a0 + a1 * a1 + a2 * a2, a0 * a3 + a1 * a4 + a2 * a5,
            a3 * a3 + a4 * a4 + a5 * a5)
