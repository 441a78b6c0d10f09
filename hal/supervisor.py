"""The safety supervisor: limits every command and turns bad inputs into a safe stop.

Every effort is clipped to [limit_lo, limit_hi] (N for cables: never below the
configured minimum, never above the configured maximum, which itself may not exceed
the drive rating) before it reaches a backend, which checks the limit again at
encode time. The supervisor faults on: non-finite values anywhere, stale encoder
feedback (more than ``encoder_stale_cycles`` cycles without a fresh sample), a
stale camera (last capture older than ``camera_stale_s``), leaving the workspace box,
a tracking error above ``max_error``, an estimated Jᵀ whose condition number (reported
by the law in ``Command.condition``) exceeds ``max_condition``, drive fault bits, any
backend error, and (when ``infeasible_cycles`` > 0) the tension distribution reporting
infeasible for more than that many consecutive cycles. Each check returns a reason
string ('' = fine): faults are values.

On a fault the loop runs :meth:`Supervisor.safe_stop_profile`: efforts ramp from the
last command to the holding effort over ``ramp_cycles`` (≤ 2) periods, then the
drives are disabled; an emergency stop disables at once.

A robot whose weight hangs on its cables (``brake_cycles`` > 0) stops differently: the
holding effort is the statics of the last estimated pose (``hold_statics``: the tensions
that carry the platform there, within the limits) instead of the fixed ``hold``, the
drives' holding brakes are commanded closed, and the drives keep those tensions for
``brake_cycles`` periods (the brakes' engage time) before they are disabled with the
brakes closed. A commanded or measured tension below ``slack_n`` (the cable is no longer
taut, which the kinematic model and the encoders assume) is a fault.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from control.types import Vector


@dataclass(frozen=True)
class SafetyConfig:
    """Supervisor limits (SI).

    Attributes:
        limit_lo, limit_hi: per-actuator effort clip (N or N·m); limit_hi ≤ rating.
        rating: per-actuator drive rating (80 N for Kamal-ol-molk).
        hold: per-actuator holding effort of the safe stop (N or N·m).
        ramp_cycles: cycles of the ramp to ``hold`` before disabling (1 or 2).
        encoder_stale_cycles: cycles without a fresh encoder sample before a fault.
        camera_stale_s: age of the last camera capture before a fault, s.
        workspace_lo, workspace_hi: task-space box (SI).
        max_error: largest |X − X_d| per axis before a fault (SI).
        max_condition: largest condition number of the estimated Jᵀ (reported by the
            law every cycle) before a fault; inf disables the check.
        hold_statics: for a suspended robot, ``f(x, theta_k, theta_m)`` → the holding
            effort per actuator at the last estimated pose x (N); None: ``hold``.
        brake_cycles: cycles the stop holds with the brakes commanded closed before it
            disables (0: no brakes, the stop of a robot that does not hang on them).
        slack_n: per actuator, a commanded or measured tension below this is a slack
            cable and a fault (N; empty: no check).
    """

    limit_lo: tuple[float, ...]
    limit_hi: tuple[float, ...]
    rating: tuple[float, ...]
    hold: tuple[float, ...]
    ramp_cycles: int = 2
    encoder_stale_cycles: int = 3
    camera_stale_s: float = 0.05
    workspace_lo: tuple[float, ...] = (-math.inf,)
    workspace_hi: tuple[float, ...] = (math.inf,)
    max_error: float = math.inf
    max_condition: float = math.inf
    #: more consecutive cycles than this with the tension distribution infeasible is a
    #: fault (0: off, the default of the hand-written robots)
    infeasible_cycles: int = 0
    hold_statics: Callable[[Vector, Vector, Vector], Sequence[float]] | None = None
    brake_cycles: int = 0
    slack_n: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        for i, (lo, hi, rat) in enumerate(zip(self.limit_lo, self.limit_hi, self.rating,
                                              strict=True)):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"safety limit of actuator {i + 1}: [{lo}, {hi}] must be finite "
                                 "with lo <= hi")
            if hi > rat or lo < -rat:
                raise ValueError(f"safety limit_hi={hi} of actuator {i + 1} exceeds the drive "
                                 f"rating {rat}; allowed: [-{rat}, {rat}]")
        if self.ramp_cycles not in (1, 2):
            raise ValueError(f"ramp_cycles={self.ramp_cycles} must be 1 or 2 (safe stop within "
                             "2 control periods)")
        if self.encoder_stale_cycles < 1 or not (self.camera_stale_s > 0):
            raise ValueError("encoder_stale_cycles >= 1 and camera_stale_s > 0 required")
        if not self.max_condition > 1.0:
            raise ValueError(f"max_condition={self.max_condition!r} must be > 1 "
                             "(a condition number is >= 1)")
        if not 0 <= self.brake_cycles <= 1000:
            raise ValueError(f"brake_cycles={self.brake_cycles} outside [0, 1000] cycles")
        if self.slack_n and len(self.slack_n) != len(self.limit_lo):
            raise ValueError(f"slack_n has {len(self.slack_n)} entries; "
                             f"{len(self.limit_lo)} actuators")
        for i, (sl, lo) in enumerate(zip(self.slack_n, self.limit_lo, strict=False)):
            if not 0.0 <= sl <= lo:
                raise ValueError(f"slack threshold {sl} N of actuator {i + 1} must be in "
                                 f"[0, limit_lo={lo}] N (a commanded tension is never below "
                                 "limit_lo)")


class Supervisor:
    """Stateful checks of one run; see the module docstring."""

    def __init__(self, cfg: SafetyConfig) -> None:
        self.cfg = cfg
        self._lo = cfg.limit_lo
        self._hi = cfg.limit_hi
        self._enc_stale = 0
        self.clipped = 0
        self._infeasible = 0

    def limit(self, u: Vector) -> tuple[list[float], str]:
        """Clip a command into the limits; a non-finite entry is a fault (reason returned)."""
        lo_, hi_ = self._lo, self._hi
        if len(u) != len(lo_):
            raise ValueError(f"command has {len(u)} entries; {len(lo_)} actuators")
        out = [lo if v < lo else hi if v > hi else v for v, lo, hi in zip(u, lo_, hi_, strict=True)]
        if out != (u if type(u) is list else list(u)):  # a clip or a NaN: the slow path
            out = []
            reason = ""
            for i, (v, lo, hi) in enumerate(zip(u, lo_, hi_, strict=True)):
                v = float(v)
                if not math.isfinite(v):
                    reason = reason or f"non-finite command {v} on actuator {i + 1}"
                    out.append(lo)
                elif v < lo:
                    out.append(lo)
                    self.clipped += 1
                elif v > hi:
                    out.append(hi)
                    self.clipped += 1
                else:
                    out.append(v)
            return out, reason
        return out, ""

    def check_encoders(self, fresh: bool, q: Vector | None) -> str:
        """'' or the fault reason for this cycle's encoder sample."""
        if q is None:
            return "no encoder sample"
        if not math.isfinite(sum(q)):  # one test for all (a finite sum: every value is)
            for v in q:
                if not math.isfinite(v):
                    return f"non-finite encoder value {_fmt(q)}"
        self._enc_stale = 0 if fresh else self._enc_stale + 1
        if self._enc_stale > self.cfg.encoder_stale_cycles:
            return (f"stale encoder feedback: {self._enc_stale} cycles without a sample "
                    f"(limit {self.cfg.encoder_stale_cycles})")
        return ""

    def check_camera(self, t: float, t_capture: float | None,
                     x: Vector | None) -> str:
        if x is not None and not all(math.isfinite(v) for v in x):
            return f"non-finite camera measurement {_fmt(x)}"
        if t_capture is not None and t - t_capture > self.cfg.camera_stale_s + 1e-9:
            return (f"stale camera: last frame {1e3 * (t - t_capture):.1f} ms old "
                    f"(limit {1e3 * self.cfg.camera_stale_s:.0f} ms)")
        return ""

    def check_state(self, x: Vector, err: Vector) -> str:
        lo, hi = self.cfg.workspace_lo, self.cfg.workspace_hi
        lim = self.cfg.max_error
        if len(lo) == len(x):  # the common case, one pass: every comparison fails on NaN
            for v, a, b in zip(x, lo, hi, strict=True):
                if not a <= v <= b:
                    break
            else:
                for e in err:
                    if not -lim <= e <= lim:
                        break
                else:
                    return ""
        check_box = len(lo) == len(x)
        for i, v in enumerate(x):
            if not math.isfinite(v):
                return f"non-finite position estimate {list(x)}"
            if check_box and not lo[i] <= v <= hi[i]:
                return (f"workspace exit: axis {i + 1} at {v:.4g} outside "
                        f"[{lo[i]:.4g}, {hi[i]:.4g}]")
        for i, e in enumerate(err):
            if not -lim <= e <= lim:
                return f"tracking error {e:.4g} on axis {i + 1} above the limit {lim:.4g}"
        return ""

    def check_command(self, cmd: object) -> str:
        """'' or the fault reason for the law's output this cycle: an estimated Jᵀ whose
        condition number is above the limit (or singular) ends the run in a safe stop."""
        cond = getattr(cmd, "condition", 0.0)
        if cond <= self.cfg.max_condition:
            return ""
        value = "inf (singular)" if math.isinf(cond) else f"{cond:.4g}"
        return (f"ill-conditioned estimated Jacobian: cond(J^T) = {value} above the limit "
                f"{self.cfg.max_condition:.4g} (check the kinematic estimates and their "
                "projection box)")

    def check_feasible(self, feasible: bool) -> str:
        """'' or the fault when the distribution has been infeasible for more than
        ``infeasible_cycles`` consecutive cycles."""
        self._infeasible = 0 if feasible else self._infeasible + 1
        lim = self.cfg.infeasible_cycles
        if lim and self._infeasible > lim:
            return (f"sustained infeasibility: no tensions in limits realise the commanded "
                    f"wrench for {self._infeasible} cycles (limit {lim})")
        return ""

    @staticmethod
    def check_drives(fault_bits: Sequence[int]) -> str:
        for i, bits in enumerate(fault_bits):
            if bits:
                return f"drive {i + 1} fault bits 0x{bits:04x}"
        return ""

    def check_slack(self, measured: Sequence[float]) -> str:
        """'' or the fault when a cable is slack: a measured (or commanded) tension below
        its ``slack_n`` threshold while the model takes every cable as taut."""
        for i, (v, lim) in enumerate(zip(measured, self.cfg.slack_n, strict=False)):
            if v < lim:
                return (f"slack cable {i + 1}: tension {v:.4g} N below the slack threshold "
                        f"{lim:.4g} N (the model takes the cables as taut)")
        return ""

    def stop_hold(self, x: Vector | None, theta_k: Vector | None = None,
                  theta_m: Vector | None = None) -> list[float]:
        """The holding effort of the safe stop: the statics of pose ``x`` with the given
        estimates when the robot hangs on its cables (``hold_statics``), else ``hold``;
        clipped into the limits. A statics that cannot be evaluated (no pose yet, a
        non-finite result) falls back to ``hold``."""
        hold = list(self.cfg.hold)
        fn = self.cfg.hold_statics
        if fn is not None and x is not None and theta_k is not None and theta_m is not None:
            try:
                u = [float(v) for v in fn(x, theta_k, theta_m)]
            except (ValueError, ArithmeticError, np.linalg.LinAlgError):
                u = []
            if len(u) == len(hold) and all(math.isfinite(v) for v in u):
                hold = u
        return self.limit(hold)[0]

    def safe_stop_profile(self, last: Vector,
                          hold_n: Sequence[float] | None = None) -> list[list[float]]:
        """Commands of the ramp to the holding effort (``ramp_cycles`` of them), clipped;
        ``hold_n`` (from :meth:`stop_hold`) instead of ``hold`` when given."""
        hold = np.asarray(self.cfg.hold if hold_n is None else hold_n, dtype=float)
        start = np.array([v if math.isfinite(v) else h for v, h in zip(last, hold, strict=True)])
        n = self.cfg.ramp_cycles
        steps = [start + (hold - start) * (k + 1) / n for k in range(n)]
        return [self.limit(s)[0] for s in steps]


def _fmt(values: object) -> str:
    """``[0.8, nan]`` rather than numpy's ``[np.float64(0.8), np.float64(nan)]``."""
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"  # type: ignore[attr-defined]
