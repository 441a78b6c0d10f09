"""Task-position estimate between camera samples.

The camera gives X at 100 Hz; the loop runs at 1 kHz. Three estimates are offered:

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
* ``"encoders_fit"`` — as ``"encoders"``, plus a correction E of the propagation map
  learnt from the camera itself: ΔX = ((s Ĵ)⁺ + E) Δq. At each camera frame the
  prediction made from the previous frame is compared with the new sample; the residual
  r (what the wrong Ĵ accumulated over one frame, plus camera noise) updates E by a
  normalised least-mean-squares step, E += μ r Δqᵀ / (|Δq|² + ε). With "encoders", a Ĵ
  off by a few per cent leaves a sawtooth of v·T·|J̃| at the camera rate (0.3–0.4 mm at
  0.5 m/s on the large CASPR robots), which the observer differentiates into velocity
  spikes and the law into tension steps; the fit removes most of it without using the
  plant's truth. The frame is then blended in as a complementary filter: the estimate
  carried to the capture time moves a fraction α (``FUSE_GAIN``) towards the camera
  sample, so the encoders give the fast part and the camera the absolute position, and
  the camera's noise reaches the estimate √(α/(2−α)) times smaller (0.1 mm of noise fed
  through the observer and K1 = 80 M is a tension noise of ~100 N on a 150 kg platform,
  and the adaptation drifted along it to its projection bounds). Used by the described
  robots' default scenario; the hand-written robots keep "encoders" (their figures and
  logs are unchanged).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from control.flat23 import gram, jt_hat
from control.robots.base import RobotModel
from control.types import Vector

MODES = ("zoh", "encoders", "encoders_fit")
#: "encoders_fit": NLMS step μ and regulariser ε (in actuator units², m² for cables: below
#: |Δq| ≈ 1 mm per frame the update fades, so camera noise at rest does not drive E)
FIT_RATE = 0.2
FIT_FLOOR = 1.0e-6
#: "encoders_fit": fraction of the camera's disagreement with the propagated estimate taken
#: at each frame (a complementary filter: the camera's noise reaches the estimate scaled
#: by √(α/(2−α)), 0.38 at α = 0.25, and what the fit leaves of the propagation error
#: is corrected within ~1/α frames)
FUSE_GAIN = 0.25


class TaskEstimator:
    """Holds or propagates the camera sample; pure (call with t, no clock).

    Args:
        robot: model whose ``jt_terms`` (or ``fast_kernels``) give Ĵ.
        mode: "zoh", "encoders" or "encoders_fit".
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
        self._fit: np.ndarray | None = None  # E of "encoders_fit", n × m
        self._cam: tuple[tuple[float, ...], tuple[float, ...]] | None = None  # last (X, q)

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
            new_q = self._q_at(cam_t if cam_t is not None else t)
            cx = tuple(map(float, cam_x))
            fused = cx
            if self.mode == "encoders_fit" and self._gain is not None and \
                    self._anchor_x is not None and self._anchor_q is not None:
                self._learn(cx, new_q)
                # the running estimate carried to the capture time, then pulled a fraction
                # of the way to the camera: encoders for the fast part, camera for the slow
                gv = np.asarray(self._gain) + (self._fit if self._fit is not None else 0.0)
                prop = np.asarray(self._anchor_x) + gv @ np.subtract(new_q, self._anchor_q)
                blend = prop + FUSE_GAIN * (np.asarray(cx) - prop)
                if np.all(np.isfinite(blend)):
                    fused = tuple(float(v) for v in blend)
            self._cam = (cx, new_q)
            self._anchor_x = fused
            self._anchor_q = new_q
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
        if self._fit is not None and aq is not None:
            dqv = np.subtract(qt, aq)
            gv = np.asarray(g) + self._fit
            return tuple(float(v) for v in np.asarray(self._anchor_x) + gv @ dqv)
        if len(qt) == 3 and len(g) == 2:  # n = 2, m = 3 unrolled (the same arithmetic)
            (g0, g1, g2), (h0, h1, h2) = g
            b0, b1, b2 = aq  # type: ignore[misc]
            d0, d1, d2 = qt[0] - b0, qt[1] - b1, qt[2] - b2
            ax, ay = self._anchor_x
            return (ax + g0 * d0 + g1 * d1 + g2 * d2, ay + h0 * d0 + h1 * d1 + h2 * d2)
        dq = [a - b for a, b in zip(qt, aq, strict=True)]  # type: ignore[arg-type]
        return tuple(x0 + sum(gi * d for gi, d in zip(row, dq, strict=True))
                     for x0, row in zip(self._anchor_x, g, strict=True))

    def _learn(self, x_new: tuple[float, ...], q_new: tuple[float, ...]) -> None:
        """One NLMS step of E from the new frame and the previous one's prediction."""
        if self._gain is None or self._cam is None:
            return
        cam_x, cam_q = self._cam
        dq = np.subtract(q_new, cam_q)
        fit = self._fit if self._fit is not None else np.zeros((len(x_new), len(dq)))
        pred = np.asarray(cam_x) + (np.asarray(self._gain) + fit) @ dq
        r = np.asarray(x_new) - pred
        upd = fit + FIT_RATE * np.outer(r, dq) / (float(dq @ dq) + FIT_FLOOR)
        # a non-finite sample (a NaN measurement the supervisor will stop on) must not
        # poison the fit
        self._fit = upd if np.all(np.isfinite(upd)) else fit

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
