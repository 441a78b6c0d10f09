"""The safety supervisor: limits every command and turns bad inputs into a safe stop.

Every effort is clipped to [limit_lo, limit_hi] (N for cables: never below the
configured minimum, never above the configured maximum, which itself may not exceed
the drive rating) before it reaches a backend, which checks the limit again at
encode time. The supervisor faults on: non-finite values anywhere, stale encoder
feedback (more than ``encoder_stale_cycles`` cycles without a fresh sample), a
stale camera (last capture older than ``camera_stale_s``), leaving the workspace box,
a tracking error above ``max_error`` (one limit per axis: metres and radians apart), an
estimated Jᵀ whose condition number (reported by the law in ``Command.condition``)
exceeds ``max_condition``, drive fault bits, any backend error, (when
``infeasible_cycles`` > 0) the tension distribution reporting infeasible for more than
that many consecutive cycles, (when ``saturated_cycles`` > 0) a command clipped or
infeasible in most cycles for a sustained stretch (see :meth:`Supervisor.check_feasible`),
and (when ``home_pose`` is given) a first camera frame farther from the homing pose than
``start_tolerance``. Each check returns a :class:`Verdict` (None = fine): which check
spoke, the kind of stop it needs (:class:`Stop`) and the message the run reports. The
``check_*`` methods give the same checks as message strings ('' = fine) for callers that
only report them.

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

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from control.types import Vector


class Stop(enum.Enum):
    """The kind of safe stop a fault needs."""

    #: ramp to the holding effort within ``ramp_cycles`` periods (a suspended robot: the
    #: brakes commanded closed first, then ``brake_cycles`` of hold), then disable
    HOLDING = "holding"
    #: disable at once, no ramp (a suspended robot: the brakes commanded first): an
    #: emergency-stop request, or a drive that has already latched its ESTOP
    EMERGENCY = "emergency"


def is_emergency(reason: str) -> bool:
    """An emergency stop disables at once (no ramp): e-stop requests and a drive that
    already latched ESTOP, as a backend or a precheck words them."""
    return "emergency stop" in reason or "ESTOP" in reason


@dataclass(frozen=True, slots=True)
class Verdict:
    """A check's finding that ends the run: a fault as a value.

    Attributes:
        check: which check or step found it: the supervisor's ``"encoders"``,
            ``"camera"``, ``"start pose"``, ``"state"``, ``"command"``, ``"limits"``,
            ``"feasibility"``, ``"drives"``, ``"slack"``; the loop's ``"activate"``,
            ``"precheck"``, ``"encoder backend"``, ``"tracker backend"``,
            ``"drive backend"``, ``"estimator"``, ``"controller"``, ``"signal"``,
            ``"internal"``.
        message: what the run reports (the log of faults, ``summary.json``).
        stop: the safe stop it needs.
    """

    check: str
    message: str
    stop: Stop = Stop.HOLDING

    @classmethod
    def of(cls, check: str, message: str) -> Verdict:
        """A verdict from a message worded elsewhere (a backend's status, a precheck, an
        exception): an emergency stop when the message is one (:func:`is_emergency`)."""
        return cls(check, message, Stop.EMERGENCY if is_emergency(message) else Stop.HOLDING)

    def __str__(self) -> str:
        return self.message


def message(verdict: Verdict | None) -> str:
    """The verdict's message, '' for None (fine)."""
    return "" if verdict is None else verdict.message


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
        max_error: largest |X − X_d| before a fault (SI): one value for every axis, or
            one per axis (``safety.max_error_m`` on position axes, ``max_error_rad`` on
            rotation axes).
        max_condition: largest condition number of the estimated Jᵀ (reported by the
            law every cycle) before a fault; inf disables the check.
        hold_statics: for a suspended robot, ``f(x, theta_k, theta_m)`` → the holding
            effort per actuator at the last estimated pose x (N); None: ``hold``.
        brake_cycles: cycles the stop holds with the brakes commanded closed before it
            disables (0: no brakes, the stop of a robot that does not hang on them).
        slack_n: per actuator, a commanded or measured tension below this is a slack
            cable and a fault (N; empty: no check).
        axis_units: unit of each task axis ("m" or "rad"), for the messages.
        saturated_cycles: the sustained-saturation limit (0: off); see
            :meth:`Supervisor.check_feasible`.
        home_pose: the homing pose the run starts from; the first camera frame must lie
            within ``start_tolerance`` of it on every axis (None: no check).
        start_tolerance: largest |X_camera − X_home| of the first frame, per axis (SI).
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
    max_error: float | tuple[float, ...] = math.inf
    max_condition: float = math.inf
    #: more consecutive cycles than this with the tension distribution infeasible is a
    #: fault (0: off, the default of the hand-written robots)
    infeasible_cycles: int = 0
    hold_statics: Callable[[Vector, Vector, Vector], Sequence[float]] | None = None
    brake_cycles: int = 0
    slack_n: tuple[float, ...] = ()
    axis_units: tuple[str, ...] = ()
    #: a command clipped or infeasible in most cycles, the count below exceeding this, is a
    #: fault (0: off; the scenarios' default ``safety.saturated_cycles`` is 1000)
    saturated_cycles: int = 0
    home_pose: tuple[float, ...] | None = None
    start_tolerance: float | tuple[float, ...] = math.inf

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
        if isinstance(self.saturated_cycles, bool) or not (
                isinstance(self.saturated_cycles, int) and self.saturated_cycles >= 0):
            raise ValueError(f"saturated_cycles={self.saturated_cycles!r} must be an integer "
                             ">= 0 (0: off)")


class Supervisor:
    """Stateful checks of one run; see the module docstring."""

    def __init__(self, cfg: SafetyConfig) -> None:
        self.cfg = cfg
        self._lo = cfg.limit_lo
        self._hi = cfg.limit_hi
        self._enc_stale = 0
        self.clipped = 0
        self._infeasible = 0
        #: the sustained-saturation count, and the cycles / saturated cycles since it was 0
        self._sat = 0
        self._sat_span = (0, 0)
        self._clipped_seen = 0
        self._err_lim: tuple[float, ...] | None = (
            None if isinstance(cfg.max_error, int | float) else tuple(cfg.max_error))
        self._frame_seen = cfg.home_pose is None

    # The checks, each returning a Verdict (None: fine), in the order a cycle runs them:
    # the encoders and the camera (sense), the state (estimate), the command, the clip and
    # the feasibility (check), the drives and the slack (after the write). The ``check_*``
    # methods below return the same checks' messages.

    def clip(self, u: Vector) -> tuple[list[float], Verdict | None]:
        """Clip a command into the limits; a non-finite entry is a fault (its verdict
        returned, the entry replaced by limit_lo)."""
        lo_, hi_ = self._lo, self._hi
        if len(u) != len(lo_):
            raise ValueError(f"command has {len(u)} entries; {len(lo_)} actuators")
        # in limits: the value itself; else (a clip, or a NaN, which fails every comparison)
        # a bound, which differs from the input and takes the slow path (list equality
        # takes an object for equal to itself, so a NaN kept as it is would pass)
        out = [v if lo <= v <= hi else lo if v < lo else hi
               for v, lo, hi in zip(u, lo_, hi_, strict=True)]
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
            return out, Verdict("limits", reason) if reason else None
        return out, None

    def encoders_verdict(self, fresh: bool, q: Vector | None) -> Verdict | None:
        """This cycle's encoder sample: missing, non-finite, or stale for more than
        ``encoder_stale_cycles`` cycles (``fresh``: the backend reported a new sample)."""
        if q is None:
            return Verdict("encoders", "no encoder sample")
        if not math.isfinite(sum(q)):  # one test for all (a finite sum: every value is)
            for v in q:
                if not math.isfinite(v):
                    return Verdict("encoders", f"non-finite encoder value {_fmt(q)}")
        self._enc_stale = 0 if fresh else self._enc_stale + 1
        if self._enc_stale > self.cfg.encoder_stale_cycles:
            return Verdict("encoders",
                           f"stale encoder feedback: {self._enc_stale} cycles without a sample "
                           f"(limit {self.cfg.encoder_stale_cycles})")
        return None

    def camera_verdict(self, t: float, t_capture: float | None,
                       x: Vector | None) -> Verdict | None:
        """The camera's measurement ``x`` (None: no new frame this cycle) and the age of
        its last capture at time ``t``; the first frame also goes through
        :meth:`start_pose_verdict`."""
        if x is not None and not all(math.isfinite(v) for v in x):
            return Verdict("camera", f"non-finite camera measurement {_fmt(x)}")
        if not self._frame_seen and x is not None:
            self._frame_seen = True
            verdict = self.start_pose_verdict(x)
            if verdict is not None:
                return verdict
        if t_capture is not None and t - t_capture > self.cfg.camera_stale_s + 1e-9:
            return Verdict("camera", f"stale camera: last frame {1e3 * (t - t_capture):.1f} ms "
                           f"old (limit {1e3 * self.cfg.camera_stale_s:.0f} ms)")
        return None

    def start_pose_verdict(self, x: Vector) -> Verdict | None:
        """The fault when the first camera frame ``x`` is farther from the homing pose
        than ``start_tolerance`` on some axis: the camera, its calibration or the homing
        disagree, and every later estimate would be built on that."""
        home = self.cfg.home_pose
        if home is None:
            return None
        if len(home) != len(x):
            raise ValueError(f"home_pose has {len(home)} axes; the camera gives {len(x)}")
        tol = self._per_axis(self.cfg.start_tolerance, len(x))
        for i, (v, h, lim) in enumerate(zip(x, home, tol, strict=True)):
            if not abs(float(v) - float(h)) <= lim:
                unit = self._unit(i)
                return Verdict("start pose", (
                    f"start check: the first camera frame {_fmt(x)} is {abs(v - h):.4g} "
                    f"{unit} from the homing pose {_fmt(home)} on axis {i + 1}, above "
                    f"the tolerance {lim:.4g} {unit} (safety.start_tolerance_{unit}); "
                    "check the camera calibration and the homing before running"))
        return None

    def _unit(self, i: int) -> str:
        units = self.cfg.axis_units
        return units[i] if i < len(units) else "m"

    @staticmethod
    def _per_axis(value: float | tuple[float, ...], n: int) -> tuple[float, ...]:
        if isinstance(value, int | float):
            return (float(value),) * n
        if len(value) != n:
            raise ValueError(f"a per-axis limit has {len(value)} entries; {n} axes")
        return tuple(value)

    def state_verdict(self, x: Vector, err: Vector) -> Verdict | None:
        """The estimated pose ``x`` (finite, inside the workspace box) and the tracking
        error ``err`` (within ``max_error`` on every axis)."""
        lo, hi = self.cfg.workspace_lo, self.cfg.workspace_hi
        lims = self._err_lim
        if lims is None:
            lims = self._err_lim = self._per_axis(self.cfg.max_error, len(err))
        if len(lo) == len(x):  # the common case, one pass: every comparison fails on NaN
            for v, a, b in zip(x, lo, hi, strict=True):
                if not a <= v <= b:
                    break
            else:
                for e, lim in zip(err, lims, strict=True):
                    if not -lim <= e <= lim:
                        break
                else:
                    return None
        check_box = len(lo) == len(x)
        for i, v in enumerate(x):
            if not math.isfinite(v):
                return Verdict("state", f"non-finite position estimate {list(x)}")
            if check_box and not lo[i] <= v <= hi[i]:
                return Verdict("state", f"workspace exit: axis {i + 1} at {v:.4g} outside "
                               f"[{lo[i]:.4g}, {hi[i]:.4g}]")
        for i, (e, lim) in enumerate(zip(err, lims, strict=True)):
            if not -lim <= e <= lim:
                unit = self._unit(i)
                return Verdict("state", f"tracking error {e:.4g} {unit} on axis {i + 1} above "
                               f"the limit {lim:.4g} {unit} (safety.max_error_{unit})")
        return None

    def command_verdict(self, cmd: object) -> Verdict | None:
        """The law's output this cycle: an estimated Jᵀ whose condition number is above
        the limit (or singular) ends the run in a safe stop."""
        cond = getattr(cmd, "condition", 0.0)
        if cond <= self.cfg.max_condition:
            return None
        value, limit = ("inf (singular)", f"{self.cfg.max_condition:.4g}") if math.isinf(
            cond) else _distinct(cond, self.cfg.max_condition)
        return Verdict("command", f"ill-conditioned estimated Jacobian: cond(J^T) = {value} "
                       f"above the limit {limit} (check the kinematic estimates and their "
                       "projection box)")

    def feasibility_verdict(self, feasible: bool, saturated: int = 0,
                            held: bool = False) -> Verdict | None:
        """The fault when the distribution has been infeasible for more than
        ``infeasible_cycles`` consecutive cycles, or the command has been saturated for a
        sustained stretch.

        Sustained saturation: a count goes up by one in every cycle whose command the law's
        final saturation (``saturated`` actuators) or :meth:`clip` clipped or whose
        distribution was infeasible, stays in a cycle in which the law held its estimates
        (``held``: the hold after a clipped cycle, ``adaptation.hold_after_clip_s``; such a
        cycle is no evidence that the limits suffice), and goes down by one (never below 0)
        in every other cycle; above ``saturated_cycles`` the run stops. So a command
        clipped in every cycle stops after ``saturated_cycles`` + 1 cycles, one clipped in
        a fraction f > 1/2 of the cycles (the others adapting) after about
        ``saturated_cycles`` / (2f − 1), and one clipped in half the cycles or fewer never.
        A frozen adaptation (``on_saturation: freeze``: every cycle clipped or held) lets
        the count only rise, so it ends in this stop after ``saturated_cycles`` + 1 clipped
        cycles at the latest instead of running on unadapted and unreported.
        """
        self._infeasible = 0 if feasible else self._infeasible + 1
        lim = self.cfg.infeasible_cycles
        if lim and self._infeasible > lim:
            return Verdict("feasibility", f"sustained infeasibility: no tensions in limits "
                           f"realise the commanded wrench for {self._infeasible} cycles "
                           f"(limit {lim})")
        slim = self.cfg.saturated_cycles
        if slim:
            clipped = self.clipped
            bad = saturated > 0 or not feasible or clipped != self._clipped_seen
            self._clipped_seen = clipped
            span, nbad = self._sat_span
            if bad:
                self._sat += 1
                self._sat_span = (span + 1, nbad + 1)
            elif held:
                if self._sat:
                    self._sat_span = (span + 1, nbad)
            elif self._sat:
                self._sat -= 1
                self._sat_span = (span + 1, nbad) if self._sat else (0, 0)
            if self._sat > slim:
                span, nbad = self._sat_span
                return Verdict("feasibility", (
                    f"sustained saturation: the command was clipped or infeasible in {nbad} "
                    f"of the last {span} cycles ({100.0 * nbad / span:.1f} %), count "
                    f"{self._sat} above safety.saturated_cycles = {slim}; the adaptation "
                    "cannot correct a command the limits cut (lower the demand or check "
                    "the effort bounds)"))
        return None

    @staticmethod
    def drives_verdict(fault_bits: Sequence[int]) -> Verdict | None:
        """The drives' fault bits after the write: any bit set is a fault."""
        for i, bits in enumerate(fault_bits):
            if bits:
                return Verdict("drives", f"drive {i + 1} fault bits 0x{bits:04x}")
        return None

    def slack_verdict(self, measured: Sequence[float]) -> Verdict | None:
        """The fault when a cable is slack: a measured (or commanded) tension below its
        ``slack_n`` threshold while the model takes every cable as taut."""
        for i, (v, lim) in enumerate(zip(measured, self.cfg.slack_n, strict=False)):
            if v < lim:
                return Verdict("slack", f"slack cable {i + 1}: tension {v:.4g} N below the "
                               f"slack threshold {lim:.4g} N (the model takes the cables as "
                               "taut)")
        return None

    # The same checks as messages ('' = fine).

    def limit(self, u: Vector) -> tuple[list[float], str]:
        """:meth:`clip` with the fault as its message ('' = fine)."""
        out, verdict = self.clip(u)
        return out, message(verdict)

    def check_encoders(self, fresh: bool, q: Vector | None) -> str:
        """:meth:`encoders_verdict`'s message ('' = fine)."""
        return message(self.encoders_verdict(fresh, q))

    def check_camera(self, t: float, t_capture: float | None, x: Vector | None) -> str:
        """:meth:`camera_verdict`'s message ('' = fine)."""
        return message(self.camera_verdict(t, t_capture, x))

    def check_start_pose(self, x: Vector) -> str:
        """:meth:`start_pose_verdict`'s message ('' = fine)."""
        return message(self.start_pose_verdict(x))

    def check_state(self, x: Vector, err: Vector) -> str:
        """:meth:`state_verdict`'s message ('' = fine)."""
        return message(self.state_verdict(x, err))

    def check_command(self, cmd: object) -> str:
        """:meth:`command_verdict`'s message ('' = fine)."""
        return message(self.command_verdict(cmd))

    def check_feasible(self, feasible: bool, saturated: int = 0, held: bool = False) -> str:
        """:meth:`feasibility_verdict`'s message ('' = fine)."""
        return message(self.feasibility_verdict(feasible, saturated, held))

    @classmethod
    def check_drives(cls, fault_bits: Sequence[int]) -> str:
        """:meth:`drives_verdict`'s message ('' = fine)."""
        return message(cls.drives_verdict(fault_bits))

    def check_slack(self, measured: Sequence[float]) -> str:
        """:meth:`slack_verdict`'s message ('' = fine)."""
        return message(self.slack_verdict(measured))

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


def _distinct(value: float, limit: float) -> tuple[str, str]:
    """``value`` and ``limit`` printed with as few significant digits (at least 4) as tell
    them apart: 1.50003 above 1.5 prints as "1.50003" and "1.5", not "1.5" and "1.5"."""
    for digits in range(4, 18):
        a, b = f"{value:.{digits}g}", f"{limit:.{digits}g}"
        if a != b:
            return a, b
    return repr(value), repr(limit)


def _fmt(values: object) -> str:
    """``[0.8, nan]`` rather than numpy's ``[np.float64(0.8), np.float64(nan)]``."""
    return "[" + ", ".join(f"{float(v):.6g}" for v in values) + "]"  # type: ignore[attr-defined]
