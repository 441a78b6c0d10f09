"""Projection of parameter estimates into a box (the paper's "simple projection algorithm")."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from control.types import Vector


def box_about(initial: Vector, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """The box initial·(1 ± fraction) (bounds ordered for negative values too).

    Raises:
        ValueError: fraction outside [0, 1).
    """
    if not (0.0 <= fraction < 1.0):
        raise ValueError(f"projection fraction={fraction!r} out of range [0, 1)")
    init = np.asarray(initial, dtype=float)
    a = init * (1.0 - fraction)
    b = init * (1.0 + fraction)
    return np.minimum(a, b), np.maximum(a, b)


def project(theta: Sequence[float], lo: Sequence[float], hi: Sequence[float]) -> list[float]:
    """Clip every estimate into [lo_i, hi_i]."""
    return [min(max(t, a), b) for t, a, b in zip(theta, lo, hi, strict=True)]


def box_about_nominal(nominal: Vector, fraction: float, zero_halfwidth: float | Vector = 0.0
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The box nominal·(1 ± fraction), centred on the *nominal* values (what the user
    knows, not the possibly wrong initial estimates); an entry whose nominal value is 0
    gets the absolute box ±``zero_halfwidth`` (in that parameter's SI unit) instead of a
    zero-width one.

    Raises:
        ValueError: fraction outside [0, 1) or a negative half-width.
    """
    lo, hi = box_about(nominal, fraction)
    half = np.broadcast_to(np.asarray(zero_halfwidth, dtype=float), lo.shape)
    if np.any(~np.isfinite(half)) or np.any(half < 0.0):
        raise ValueError(f"projection half-width {zero_halfwidth!r} must be finite and >= 0")
    zero = np.asarray(nominal, dtype=float) == 0.0
    return np.where(zero, -half, lo), np.where(zero, half, hi)
