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


class StreamingMetrics:
    """:func:`tracking_metrics` over rows that arrive in chunks, in bounded memory.

    A run log hands its rows block by block (:class:`hal.runlog.RunLog` ``on_block``);
    this keeps the sums (Σ e², the trapezoidal ∫ t |e| dt with the previous chunk's last
    row carried over), the running max |e| and only the chunks that can still fall in the
    steady-state window (the last ``steady_s`` seconds), so an hour-long 1 kHz run costs
    the same memory as a 20 s one. Times must not decrease from one row to the next (a
    log's cannot). Equal to :func:`tracking_metrics` over the concatenated rows up to the
    order of the floating-point sums (~1e-16 relative).
    """

    def __init__(self, n_axes: int, steady_s: float = 5.0) -> None:
        self.n_axes = n_axes
        self.steady_s = steady_s
        self.count = 0
        self._sq = np.zeros(n_axes)
        self._max = np.zeros(n_axes)
        self._itae = np.zeros(n_axes)
        self._prev: tuple[float, np.ndarray] | None = None  # last (t, t·|e|) seen
        self._tail: list[tuple[np.ndarray, np.ndarray]] = []

    def add(self, t: np.ndarray, err: np.ndarray) -> None:
        """Add rows: times ``t`` (N,) s and errors ``err`` (N, n_axes)."""
        t = np.asarray(t, dtype=float)
        if len(t) == 0:
            return
        err = np.asarray(err, dtype=float).reshape(len(t), self.n_axes)
        absd = np.abs(err)
        self._sq += np.sum(err**2, axis=0)
        self._max = np.maximum(self._max, absd.max(axis=0)) if self.count else absd.max(axis=0)
        y = t[:, None] * absd
        if self._prev is not None:
            tt = np.concatenate(([self._prev[0]], t))
            yy = np.concatenate((self._prev[1][None, :], y))
        else:
            tt, yy = t, y
        if len(tt) > 1:  # the trapezoid of numpy.trapezoid, chunk by chunk
            self._itae += np.sum(np.diff(tt)[:, None] * (yy[1:] + yy[:-1]) / 2.0, axis=0)
        self._prev = (float(t[-1]), y[-1].copy())
        self.count += len(t)
        self._tail.append((t.copy(), err.copy()))
        start = float(t[-1]) - self.steady_s + 1e-12
        while len(self._tail) > 1 and self._tail[0][0][-1] < start:
            self._tail.pop(0)  # every row of it is before the window, now and later

    def metrics(self) -> dict[str, list[float]]:
        """The dict of :func:`tracking_metrics` (NaN per axis when no row came)."""
        if not self.count:
            nan = [float("nan")] * self.n_axes
            return {k: nan for k in ("rms_error", "itae", "max_error", "steady_rms_error",
                                     "steady_max_error")}
        t = np.concatenate([c[0] for c in self._tail])
        err = np.concatenate([c[1] for c in self._tail])
        ss = err[t >= t[-1] - self.steady_s + 1e-12]
        return {
            "rms_error": np.sqrt(self._sq / self.count).tolist(),
            "itae": (self._itae if self.count > 1 else np.zeros(self.n_axes)).tolist(),
            "max_error": self._max.tolist(),
            "steady_rms_error": np.sqrt(np.mean(ss**2, axis=0)).tolist(),
            "steady_max_error": np.abs(ss).max(axis=0).tolist(),
        }
