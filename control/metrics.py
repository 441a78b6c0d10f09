"""Tracking metrics per task axis (SI units of the task coordinates)."""

from __future__ import annotations

import numpy as np


def tracking_metrics(t: np.ndarray, err: np.ndarray, steady_s: float = 5.0) -> dict[str, list[float]]:
    """RMS, ITAE, max |e|, and steady-state RMS and max over the last ``steady_s`` seconds.

    Args:
        t: times, s, shape (N,).
        err: errors X − X_d, shape (N, n).
        steady_s: length of the steady-state window at the end of the run, s.

    Returns:
        dict of per-axis lists: rms_error, itae (∫ t |e| dt, trapezoidal), max_error,
        steady_rms_error, steady_max_error.
    """
    t = np.asarray(t, dtype=float)
    err = np.asarray(err, dtype=float)
    if err.ndim != 2:  # one axis as a flat array (an empty (0, n) array cannot be reshaped)
        err = err.reshape(len(t), -1)
    if len(t) == 0:
        nan = [float("nan")] * err.shape[1]
        return {k: nan for k in ("rms_error", "itae", "max_error", "steady_rms_error",
                                 "steady_max_error")}
    ss = err[t >= t[-1] - steady_s + 1e-12]
    absd = np.abs(err)
    itae = np.trapezoid(t[:, None] * absd, t, axis=0) if len(t) > 1 else np.zeros(err.shape[1])
    return {
        "rms_error": np.sqrt(np.mean(err**2, axis=0)).tolist(),
        "itae": np.asarray(itae).tolist(),
        "max_error": absd.max(axis=0).tolist(),
        "steady_rms_error": np.sqrt(np.mean(ss**2, axis=0)).tolist(),
        "steady_max_error": np.abs(ss).max(axis=0).tolist(),
    }
