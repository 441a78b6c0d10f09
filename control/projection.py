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
