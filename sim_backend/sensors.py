"""Sensor models of the simulated rig.

* Encoders: ``counts_per_rev`` counts per drum revolution (30 000 ppr × 4 quadrature
  by default); a cable actuator turns a drum of ``drum_radius_m``, so one count is
  2π r / counts_per_rev of cable (1.57 µm for r = 3 cm). Positions are quantised
  relative to the homing position, which is known exactly (homing to known lengths).
  Revolute actuators: one count is 2π / counts_per_rev rad.
* Camera: samples the true task position at ``rate_hz`` (frame k at k / rate_hz),
  adds Gaussian noise of standard deviation ``noise_m`` per axis, and delivers each
  sample ``latency_s`` after capture; ``dropout`` is the probability a frame is lost;
  ``latency_jitter_s`` adds to each frame's latency a uniform delay in [0, jitter] (its own
  seeded stream), frames still delivered in order (a later frame never overtakes).
* Velocity sensor (only for the laws that assume one: Remark 1): the true velocity
  plus Gaussian noise ``velocity_noise``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EncoderModel:
    """Quantising encoder; see the module docstring."""

    counts_per_rev: int = 120_000
    drum_radius_m: float = 0.03
    kind: str = "cable"

    @property
    def resolution(self) -> float:
        """Actuator position per count: m (cable) or rad (revolute)."""
        turn = 2.0 * math.pi
        return turn * self.drum_radius_m / self.counts_per_rev if self.kind == "cable" else (
            turn / self.counts_per_rev)

    def counts(self, q: np.ndarray, q_home: np.ndarray) -> np.ndarray:
        """Integer counts since homing."""
        return np.rint((np.asarray(q) - q_home) / self.resolution).astype(np.int64)

    def measure(self, q: np.ndarray, q_home: np.ndarray) -> np.ndarray:
        """Quantised actuator positions."""
        return q_home + self.counts(q, q_home) * self.resolution


class CameraModel:
    """Noisy, delayed, sampled position measurement; see the module docstring."""

    def __init__(self, rate_hz: float = 100.0, noise_m: float = 1e-4, latency_s: float = 0.0,
                 dropout: float = 0.0, rng: np.random.Generator | None = None,
                 latency_jitter_s: float = 0.0,
                 jitter_rng: np.random.Generator | None = None) -> None:
        if not (rate_hz > 0):
            raise ValueError(f"camera rate_hz={rate_hz!r} must be > 0")
        if not (noise_m >= 0 and latency_s >= 0 and 0 <= dropout < 1):
            raise ValueError("camera noise_m >= 0, latency_s >= 0 and 0 <= dropout < 1 required")
        self.rate_hz = rate_hz
        self.noise_m = noise_m
        self.latency_s = latency_s
        self.dropout = dropout
        self.rng = rng or np.random.default_rng(0)
        self._next_frame = 0
        self._pending: deque[tuple[float, int, tuple[float, ...]]] = deque()
        #: noise drawn ahead in blocks (no dropout: the camera's generator draws nothing
        #: else, and a block of standard normals is the same stream as draws of n)
        self._noise: list[float] = []
        self._noise_at = 0
        if not latency_jitter_s >= 0:
            raise ValueError(f"camera latency_jitter_s={latency_jitter_s!r} must be >= 0 s")
        self.latency_jitter_s = latency_jitter_s
        self._jrng = jitter_rng or np.random.default_rng(1)
        #: per pending frame, its delivery time (with jitter only)
        self._due_at: deque[float] = deque()
        self._last_due = -math.inf

    def due(self, t: float) -> bool:
        """True when a frame is captured at or before t and not yet taken."""
        return self._next_frame / self.rate_hz <= t + 1e-9

    def capture(self, t: float, x_true: np.ndarray | tuple[float, ...]) -> None:
        """Take the frame that is due at ``t`` from the true position."""
        seq = self._next_frame
        t_cap = seq / self.rate_hz
        self._next_frame += 1
        n = len(x_true)
        if self.dropout:
            noise = self.rng.standard_normal(n) * self.noise_m
            if self.rng.random() < self.dropout:
                return
            x = tuple((np.asarray(x_true, dtype=float) + noise).tolist())
        else:
            i = self._noise_at
            if i + n > len(self._noise):
                self._noise = (self.rng.standard_normal(1024 * n) * self.noise_m).tolist()
                i = 0
            self._noise_at = i + n
            nz = self._noise
            if n == 2:  # the same sums, unrolled (the ARAS-Diamond samples every cycle)
                x = (float(x_true[0]) + nz[i], float(x_true[1]) + nz[i + 1])
            else:
                x = tuple([float(v) + nz[i + j] for j, v in enumerate(x_true)])
        self._pending.append((t_cap, seq, x))
        if self.latency_jitter_s:
            due = max(self._last_due, t_cap + self.latency_s
                      + float(self._jrng.uniform(0.0, self.latency_jitter_s)))
            self._last_due = due
            self._due_at.append(due)

    def deliver(self, t: float) -> tuple[float, int, tuple[float, ...]] | None:
        """The newest captured sample whose delivery time (capture + latency) ≤ t."""
        out = None
        if self.latency_jitter_s:
            while self._pending and self._due_at[0] <= t + 1e-9:
                self._due_at.popleft()
                out = self._pending.popleft()
            return out
        while self._pending and self._pending[0][0] + self.latency_s <= t + 1e-9:
            out = self._pending.popleft()
        return out
