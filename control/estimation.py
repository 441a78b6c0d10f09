"""Task-position estimate between camera samples.

The camera gives X at 100 Hz; the loop runs at 1 kHz. Two estimates are offered:

* ``"zoh"`` — hold the last camera sample (what the paper does). At 0.25 m/s the
  average staleness of 5 ms is a 1.25 mm lag.
* ``"encoders"`` — propagate the last camera sample with the encoder increments
  since its capture: ΔX = (s Ĵ)⁺ Δq, with Ĵ the current *estimated* Jacobian and
  s = −1 for cable robots (q̇ = −J Ẋ: a cable shortens when the end-effector moves
  toward its anchor, and Jᵀ u is the pulling force) or +1 for revolute robots
  (q̇ = J Ẋ). The camera sample is paired with the encoder reading latched at its
  capture time (a short history is kept), which also compensates camera latency.
  An error of the estimated kinematics scales only the increment over one camera
  period, not the absolute position, which stays camera-based.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from control.flat23 import gram, jt_hat
from control.robots.base import RobotModel
from control.types import Vector

MODES = ("zoh", "encoders")


class TaskEstimator:
    """Holds or propagates the camera sample; pure (call with t, no clock).

    Args:
        robot: model whose ``jt_terms`` (or ``fast_kernels``) give Ĵ.
        mode: "zoh" or "encoders".
        history_s: how long encoder readings are kept for pairing with late camera
            samples, s.
    """

    def __init__(self, robot: RobotModel, mode: str = "encoders", history_s: float = 0.1) -> None:
        if mode not in MODES:
            raise ValueError(f"estimator mode={mode!r} unknown; allowed: {', '.join(MODES)}")
        self.robot = robot
        self.mode = mode
        self.history_s = history_s
        self.sign = -1.0 if robot.actuator_kind == "cable" else 1.0
        kern = getattr(robot, "fast_kernels", None)
        self._jt = kern()[0] if kern is not None and (robot.n, robot.m) == (2, 3) else None
        self._hist: deque[tuple[float, tuple[float, ...]]] = deque()
        self._anchor_x: tuple[float, ...] | None = None
        self._anchor_q: tuple[float, ...] | None = None
        self._gain: tuple[tuple[float, ...], ...] | None = None

    def _q_at(self, t: float) -> tuple[float, ...]:
        best = self._hist[-1][1]
        for tk, qk in reversed(self._hist):
            best = qk
            if tk <= t + 1e-9:
                break
        return best

    def update(self, t: float, q: Vector, cam_x: Vector | None,
               cam_t: float | None, theta_k: Vector) -> tuple[float, ...]:
        """Estimate X at time t.

        Args:
            t: now, s.
            q: encoder actuator positions now.
            cam_x, cam_t: a *new* camera sample and its capture time, or None.
            theta_k: current kinematic estimates (for Ĵ).
        """
        qt = tuple(q)
        hist = self._hist
        hist.append((t, qt))
        if hist[0][0] < t - self.history_s:
            hist.popleft()
        if cam_x is not None:
            self._anchor_x = tuple(map(float, cam_x))
            self._anchor_q = self._q_at(cam_t if cam_t is not None else t)
            self._gain = None
        if self._anchor_x is None:
            raise ValueError("no camera sample yet: the estimator needs one to start")
        if self.mode == "zoh":
            return self._anchor_x
        if self._gain is None:
            # (s Ĵ)⁺ at the anchor, with the estimates of the anchor's time: one
            # evaluation per camera frame, not per control cycle
            self._gain = self._propagation_gain(theta_k)
        g = self._gain
        aq = self._anchor_q
        if len(qt) == 3 and len(g) == 2:  # n = 2, m = 3 unrolled (the same arithmetic)
            (g0, g1, g2), (h0, h1, h2) = g
            b0, b1, b2 = aq  # type: ignore[misc]
            d0, d1, d2 = qt[0] - b0, qt[1] - b1, qt[2] - b2
            ax, ay = self._anchor_x
            return (ax + g0 * d0 + g1 * d1 + g2 * d2, ay + h0 * d0 + h1 * d1 + h2 * d2)
        dq = [a - b for a, b in zip(qt, aq, strict=True)]  # type: ignore[arg-type]
        return tuple(x0 + sum(gi * d for gi, d in zip(row, dq, strict=True))
                     for x0, row in zip(self._anchor_x, g, strict=True))

    def _propagation_gain(self, theta_k: Vector) -> tuple[tuple[float, ...], ...]:
        """Rows of (s Ĵ)⁺ = s (ĴᵀĴ)⁻¹ Ĵᵀ at the anchor (Ĵᵀ = A is n × m)."""
        x0, q0 = self._anchor_x, self._anchor_q
        if self._jt is not None:
            y0, yks = self._jt(x0[0], x0[1], *q0)  # type: ignore[index, misc]
            a = jt_hat(y0, yks, theta_k)
            a0, a1, a2, a3, a4, a5 = a
            p00, p01, p11 = gram(a)
            det = p00 * p11 - p01 * p01
            if not det > 1e-12 * (p00 * p11):
                # Ĵ singular: hold the frame (the law reports cond(Ĵᵀ) and the
                # supervisor stops the run; nothing here may raise)
                return ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
            s = self.sign / det
            return ((s * (p11 * a0 - p01 * a3), s * (p11 * a1 - p01 * a4), s * (p11 * a2 - p01 * a5)),
                    (s * (p00 * a3 - p01 * a0), s * (p00 * a4 - p01 * a1), s * (p00 * a5 - p01 * a2)))
        jt = self.robot.jacobian_t(np.asarray(x0), np.asarray(q0), np.asarray(theta_k, dtype=float))
        pinv = np.linalg.pinv(self.sign * jt.T)
        return tuple(tuple(float(v) for v in row) for row in pinv)
