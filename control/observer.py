"""The velocity-error observer (8) of Theorem 1, discretised exactly.

Continuous form: ν = q_c + δ X̃,  q̇_c = −δ q_c − δ² X̃ — a "dirty derivative"
ν(s) = δ s / (s + δ) · X̃(s). With X̃ held constant over one period T (zero-order
hold, which is what a sampled controller applies), the exact update is

    q_c[k+1] = a q_c[k] − δ (1 − a) X̃[k],   a = exp(−δ T),

and ν[k] = q_c[k] + δ X̃[k]. Forward Euler (a ≈ 1 − δT) turns into a bare
difference at δT = 1 and is unstable beyond δT = 2; this form is exact for any T.
"""

from __future__ import annotations

import math


def observer_coefficients(delta: float, period_s: float) -> tuple[float, float]:
    """(a, b) with q_c[k+1] = a q_c[k] + b X̃[k] for observer gain δ (1/s) and period T (s).

    Raises:
        ValueError: δ or T not positive and finite.
    """
    if not (math.isfinite(delta) and delta > 0.0):
        raise ValueError(f"observer gain delta={delta!r} must be a finite value > 0 (1/s)")
    if not (math.isfinite(period_s) and period_s > 0.0):
        raise ValueError(f"period_s={period_s!r} must be a finite value > 0 (s)")
    a = math.exp(-delta * period_s)
    return a, -delta * (1.0 - a)


def observer_initial_state(delta: float, err0: tuple[float, ...]) -> tuple[float, ...]:
    """q_c(0) = −δ X̃(0), so that ν(0) = 0 (no initial velocity-error kick)."""
    return tuple(-delta * e for e in err0)
