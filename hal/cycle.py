"""One control period in named steps: sense → estimate → decide → check → act → confirm →
record.

Each step is a method of :class:`Cycle` and returns a :class:`~hal.supervisor.Verdict`
when the run must stop (None: go on); the supervisor judges each step's output before the
next step uses it:

- :meth:`Cycle.sense`: read the encoders and the tracker; the encoder sample, the two
  backends' statuses and the camera frame are checked, in that order.
- :meth:`Cycle.estimate`: X between camera samples (the estimator); the estimate and the
  tracking error are checked (finite, inside the workspace, within ``max_error``).
- :meth:`Cycle.decide`: the law's update, from the estimate and the reference.
- :meth:`Cycle.check`: the law's command: the condition of the estimated Jᵀ, the clip
  into the limits, the distribution's feasibility and the sustained saturation.
- :meth:`Cycle.act`: write the clipped command to the drives.
- :meth:`Cycle.confirm`: what the drives tell after the write (fault bits; measured
  tensions against ``slack_n``). The command was sent, so the cycle is recorded even when
  this faults.
- :meth:`Cycle.record`: the log row (and the observer) and the progress report.

A fault ends the cycle at the first verdict, so the order of the checks above is the
order in which faults are reported when several hold at once. The steps keep what they
produce on the cycle (``q``, ``x_est``, ``err``, ``cmd``, ``state``, ``u``, ``last_u``),
where the next step and the safe stop find it. The lockstep and the real-time runs run
the same steps; only :class:`hal.loop.ControlLoop`'s clock differs.

A backend or a check extends one step: a subclass of :class:`Cycle` overrides that step
(calling the base method) and is given to :class:`hal.loop.ControlLoop` as ``cycle``; a
new supervisor check is a ``*_verdict`` method the step of its input calls. The calls a
step makes are bound once per run (:meth:`Cycle.bind`): an attribute look-up costs a fair
part of a lockstep cycle, and the objects do not change during a run.
"""

from __future__ import annotations

import operator
from typing import Any

import numpy as np

from control.types import Measurement, Reference
from hal.base import Status
from hal.supervisor import Verdict

_OK = Status.OK
_BAD = (Status.ERROR, Status.FAULT)
_SUB = operator.sub
#: what a law may raise on bad numbers (a fault, not a crash)
_LAW_ERRORS = (ValueError, ArithmeticError, np.linalg.LinAlgError)


class Cycle:
    """The steps of one control period over a :class:`~hal.loop.ControlLoop`'s rig, law,
    estimator and supervisor, and what they hand each other; see the module docstring.

    What the steps hand each other stays on the cycle after the run, for the safe stop
    and its log rows: ``q`` (encoder positions), ``x_est`` (the estimated pose), ``err``
    (x_est − x_d), ``cmd`` (the law's command), ``state`` (the law's state, None before
    the first update), ``u`` (the clipped command), ``last_u`` (the last command written,
    where the stop's ramp starts; the holding effort before the first write) and ``held``
    ((x_est, err, cmd, state, q) of the last logged cycle; None: nothing logged).
    """

    __slots__ = (
        "loop", "q", "cam_x", "cam_t", "last_cap", "x_est", "err", "cmd", "state", "u",
        "last_u", "held",
        # bound by bind()
        "dt", "xs", "xds", "xdds", "truth", "read_enc", "read_trk", "enc_fault",
        "trk_fault", "write", "fault_bits", "measured", "drive_fault", "encoders_verdict",
        "camera_verdict", "state_verdict", "command_verdict", "clip", "feasibility_verdict",
        "drives_verdict", "slack_verdict", "est_update", "law_update", "init_state",
        "theta_k0", "velocity_fn", "log_row", "progress", "every")

    def __init__(self, loop: Any) -> None:
        # loop: the hal.loop.ControlLoop that runs this cycle (not imported here: the
        # loop imports this module)
        self.loop = loop
        self.q: Any = None
        self.cam_x: Any = None
        self.cam_t: float | None = None
        #: capture time of the last camera frame (0: the start counts as one)
        self.last_cap: float | None = 0.0
        self.x_est: Any = None
        self.err: tuple[float, ...] = ()
        self.cmd: Any = None
        self.state: Any = None
        self.u: list[float] = []
        self.last_u: list[float] = list(loop.sup.cfg.hold)
        self.held: tuple | None = None

    def bind(self) -> None:
        """Bind the calls the steps make (once per run, after the rig is activated)."""
        loop = self.loop
        rig, sup, law = loop.rig, loop.sup, loop.law
        self.dt = loop.period_s
        self.xs, self.xds, self.xdds = loop.ref
        self.truth = rig.truth
        self.read_enc, self.read_trk = rig.encoders.read, rig.tracker.read
        self.enc_fault = lambda: rig.encoders.fault
        self.trk_fault = lambda: rig.tracker.fault
        self.drive_fault = lambda: rig.drives.fault
        self.write, self.fault_bits = rig.drives.write, rig.drives.fault_bits
        measured = getattr(rig.drives, "measured_effort", None)
        self.measured = measured if sup.cfg.slack_n and measured is not None else None
        self.encoders_verdict, self.camera_verdict = sup.encoders_verdict, sup.camera_verdict
        self.state_verdict, self.command_verdict = sup.state_verdict, sup.command_verdict
        self.clip, self.feasibility_verdict = sup.clip, sup.feasibility_verdict
        self.drives_verdict, self.slack_verdict = sup.drives_verdict, sup.slack_verdict
        self.est_update, self.law_update, self.init_state = (
            loop.est.update, law.update, law.init_state)
        self.theta_k0 = law.theta_k0
        self.velocity_fn = loop.velocity_fn
        self.log_row = loop._log_row if loop.log is not None else None
        self.progress, self.every = loop.progress, loop.progress_every

    def sense(self, t: float) -> Verdict | None:
        """Read the encoders and the tracker at time ``t``; check the encoder sample, the
        encoders' and the tracker's statuses and the camera frame, in that order."""
        es, enc = self.read_enc(t)
        ts_, trk = self.read_trk(t)
        q = self.q = enc.q if enc is not None else None
        verdict = self.encoders_verdict(es is _OK, q)
        if verdict is None and es in _BAD:
            verdict = Verdict.of("encoder backend", f"encoders: {self.enc_fault() or es.value}")
        if ts_ is _OK:
            cam_x = self.cam_x = trk.x  # type: ignore[union-attr]
            self.last_cap = self.cam_t = trk.t_capture  # type: ignore[union-attr]
        else:
            cam_x = self.cam_x = self.cam_t = None
        if verdict is None and ts_ in _BAD:
            verdict = Verdict.of("tracker backend", f"tracker: {self.trk_fault() or ts_.value}")
        return verdict or self.camera_verdict(t, self.last_cap, cam_x)

    def estimate(self, t: float, k: int) -> Verdict | None:
        """X at time ``t`` (the estimator, from the encoders and a new camera frame if one
        came) and its error against the reference of cycle ``k``; check both."""
        state = self.state
        try:
            x_est = self.x_est = self.est_update(
                t, self.q, self.cam_x, self.cam_t,
                state.theta_k if state is not None else self.theta_k0)
        except (ValueError, ArithmeticError) as exc:
            return Verdict.of("estimator", f"estimator: {exc}")
        err = self.err = tuple(map(_SUB, x_est, self.xs[k]))
        return self.state_verdict(x_est, err)

    def decide(self, t: float, k: int) -> Verdict | None:
        """The law's update at time ``t`` towards the reference of cycle ``k`` (its state
        initialised at the first cycle); a law that raises is a fault."""
        vel = self.velocity_fn
        meas = Measurement(t, self.x_est, self.q, vel() if vel else None)
        r = Reference(self.xs[k], self.xds[k], self.xdds[k])
        try:
            if self.state is None:
                self.state = self.init_state(t, self.dt, meas, r)
            self.cmd, self.state = self.law_update(t, self.dt, meas, r, self.state)
        except _LAW_ERRORS as exc:
            return Verdict.of("controller", f"controller: {exc}")
        return None

    def check(self, t: float) -> Verdict | None:
        """The law's command: the condition of the estimated Jᵀ, the clip into the limits
        (``u``), the distribution's feasibility and the sustained saturation."""
        cmd = self.cmd
        verdict = self.command_verdict(cmd)
        if verdict is not None:
            return verdict
        self.u, verdict = self.clip(cmd.u)
        return verdict or self.feasibility_verdict(bool(cmd.feasible), cmd.saturated,
                                                   t < self.state.hold_until_s)

    def act(self, t: float) -> Verdict | None:
        """Write the clipped command to the drives; a refused write is a fault."""
        if self.write(t, self.u) is not _OK:  # type: ignore[arg-type]
            return Verdict.of("drive backend", f"drives: {self.drive_fault() or 'write failed'}")
        return None

    def confirm(self) -> Verdict | None:
        """What the drives report after the write: fault bits, then (when ``slack_n`` is
        set and the drives measure it) a slack cable. The written command becomes the
        stop's starting point whatever they report."""
        verdict = self.drives_verdict(self.fault_bits())
        if verdict is None and self.measured is not None:
            verdict = self.slack_verdict(self.measured())
        self.last_u = self.u
        return verdict

    def record(self, t: float, k: int) -> None:
        """The log row of cycle ``k`` (and the observer's copy), and every ``every``
        cycles the progress report."""
        if self.log_row is not None:
            x_est, err, cmd, state, q = held = (self.x_est, self.err, self.cmd, self.state,
                                                self.q)
            self.log_row(t, x_est, k, err, cmd, self.u, state, q, self.truth)
            self.held = held
        if self.progress and k % self.every == 0:
            self.progress(k, t, self.err, self.u)
