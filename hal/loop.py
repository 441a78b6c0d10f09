"""The fixed-rate control loop.

One cycle is the named steps of :mod:`hal.cycle`: sense (encoders, tracker) → estimate
(X between camera samples) → decide (the law) → check (the command, clipped) → act
(write the drives) → confirm (the drives' report) → record (the log), the supervisor
judging each step's output. Nothing in a cycle raises: backend statuses, law errors and
the supervisor's findings become a :class:`~hal.supervisor.Verdict`, and a verdict runs
the supervisor's safe stop (ramp to the holding effort within
``ramp_cycles`` ≤ 2 periods, then disable) before the loop returns. For a robot that
hangs on its cables (``SafetyConfig.brake_cycles`` > 0) the holding effort is the statics
of the last estimated pose, the drives' brakes are commanded closed with the ramp, and
the drives hold for ``brake_cycles`` periods while the brakes close before they are
disabled; an emergency stop of such a robot commands the brakes before it cuts power.

Time comes from a clock object: :class:`LockstepClock` advances a simulated rig
instead of sleeping (deterministic, faster than real time); real-time clocks
(absolute monotonic deadlines) live in :mod:`hal.rt`.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from control.estimation import TaskEstimator
from control.laws import Law, LawState
from hal.base import Rig
from hal.cycle import Cycle
from hal.errors import HalError
from hal.logcolumns import axis_unit
from hal.runlog import RunLog
from hal.supervisor import Stop, Supervisor, Verdict, is_emergency

__all__ = ["ControlLoop", "Cycle", "LockstepClock", "LoopResult", "Terminated", "is_emergency",
           "log_columns", "terminate_gracefully"]


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP during a run (see :func:`terminate_gracefully`): the loop treats
    it like Ctrl-C, a graceful safe stop, and records which signal it was."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
        self.signame = signal.Signals(signum).name


#: the signals held off while a safe stop, the shutdown and the log are finishing
_DEFERRED = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))


@contextlib.contextmanager
def terminate_gracefully() -> Iterator[None]:
    """While inside, SIGTERM and SIGHUP raise :class:`Terminated` in the main thread, so
    ``kill``, ``timeout`` or a closed terminal take the same safe-stop path as Ctrl-C
    (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    def raise_terminated(signum: int, _frame: object) -> None:
        raise Terminated(signum)

    names = [n for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n)]
    old = {n: signal.signal(getattr(signal, n), raise_terminated) for n in names}
    try:
        yield
    finally:
        for n, handler in old.items():
            signal.signal(getattr(signal, n), handler)


@contextlib.contextmanager
def _signals_deferred() -> Iterator[list[int]]:
    """Hold off SIGINT, SIGTERM and SIGHUP for the duration (main thread only); yields a
    list of the signals that arrived meanwhile. The safe stop and the shutdown run to
    their end."""
    got: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield got
        return
    old = {sig: signal.signal(sig, lambda signum, _f: got.append(signum)) for sig in _DEFERRED}
    try:
        yield got
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


class LockstepClock:
    """Simulated time: ``wait_next`` advances the rig's plant by one period."""

    realtime = False

    def __init__(self, rig: Rig, period_s: float) -> None:
        if rig.lockstep is None:
            raise ValueError(f"backend {rig.backend!r} has no lockstep mode")
        self._adv = rig.lockstep.advance  # type: ignore[attr-defined]
        self.period_s = period_s
        self.overruns = 0

    def start(self) -> None:
        pass

    def wait_next(self, k: int) -> None:
        self._adv(self.period_s)


@dataclass
class LoopResult:
    """What a loop run produced."""

    cycles: int
    state: LawState | None
    faults: list[str] = field(default_factory=list)
    interrupted: bool = False
    #: the signal that ended the run (SIGINT for Ctrl-C, SIGTERM, SIGHUP), if one did
    signum: int | None = None
    stop_cycles: int = 0
    saturations: int = 0
    #: the safe stop's report (filled in by the application: summary.json → stop)
    stop: dict | None = None
    #: the verdict that ended the run (None: every cycle ran)
    verdict: Verdict | None = None


def log_columns(robot, law: Law, timing: bool = False) -> list[str]:  # noqa: ANN001
    """Column names of the run log for ``robot`` (units as suffixes).

    With ``timing`` (real-time runs) two more: ``late_us``, how late the cycle woke
    after its deadline, and ``cycle_us``, how long its work took up to the wait.
    Lockstep runs leave them out so that a seed's log stays identical bit for bit.
    """
    unit = robot.task_unit
    eff = "n" if robot.actuator_kind == "cable" else "nm"
    qunit = "m" if robot.actuator_kind == "cable" else "rad"
    ax = robot.task_axes
    au = {a: axis_unit(a, unit) for a in ax}  # an orientation axis is in rad
    cols = ["t_s"]
    cols += [f"{a}_{au[a]}" for a in ax]
    cols += [f"{a}_d_{au[a]}" for a in ax]
    cols += [f"e_{a}_{au[a]}" for a in ax]
    cols += [f"nu_{a}_{au[a]}_per_s" for a in ax]
    cols += [f"u{i + 1}_{eff}" for i in range(robot.m)]
    cols += [f"est_{p}" for p in robot.kin_names + robot.dyn_names]
    cols += [f"q{i + 1}_{qunit}" for i in range(robot.m)]
    cols += [f"{name}_m" for name in getattr(robot, "extra_log_names", ())]
    cols += [f"{a}_true_{au[a]}" for a in ax]
    cols += ["saturated", "feasible"]
    cols += [f"est_{name}" for name in friction_log_names(law, ax)]
    if timing:
        cols += ["late_us", "cycle_us"]
    return cols


def friction_log_names(law: Law, axes: tuple[str, ...]) -> list[str]:
    """The friction estimates the log carries (``est_coulomb_1`` …): those of the terms
    the law has on (control.friction), none for a law without them."""
    fr = getattr(law, "friction", None)
    if fr is None or not fr.active:
        return []
    mask = fr.mask()
    return [n for n, on in zip(fr.names(axes), mask, strict=True) if on]


def _friction_index(law: Law) -> tuple[int, ...]:
    fr = getattr(law, "friction", None)
    if fr is None or not fr.active:
        return ()
    return tuple(int(i) for i in np.flatnonzero(fr.mask()))


class ControlLoop:
    """Runs a law on a rig at a fixed rate; see the module docstring.

    Args:
        rig: configured devices (the loop activates and shuts them down).
        law: the controller; its ``init_state`` is called at the first cycle.
        ref: (x, xd, xdd) tables, each a list of per-cycle tuples.
        period_s: control period, s.
        supervisor: the safety supervisor.
        estimator: X between camera samples.
        x_home: the homing pose (anchors the estimator before the first frame).
        log: the run log (or None).
        clock: LockstepClock or a real-time clock.
        velocity_fn: measured velocity for laws that need it (sim only).
        progress: called as progress(k, t, err, u) every ``progress_every`` cycles.
        observer: called as observer(row, stopping) with each row written to the log
            (the tuple in ``log.columns`` order; ``stopping`` on the safe stop's rows),
            in the loop's thread: it must only hand the row on (telemetry queues it).
        precheck: called as precheck(rig, clock) once the drives are enabled and before
            the first cycle (e.g. the polarity check of ``paradapt.polarity``): '' to go
            on, else the reason, which stops the run safely before the trajectory starts.

    The class attribute ``cycle`` is the :class:`~hal.cycle.Cycle` type whose steps run
    each period (a subclass extends a step).
    """

    cycle: type[Cycle] = Cycle

    def __init__(self, rig: Rig, law: Law, ref: tuple[list, list, list], period_s: float,
                 supervisor: Supervisor, estimator: TaskEstimator, x_home: np.ndarray,
                 log: RunLog | None, clock: object,
                 velocity_fn: Callable[[], np.ndarray] | None = None,
                 progress: Callable[[int, float, tuple, list], None] | None = None,
                 progress_every: int = 500,
                 observer: Callable[[tuple, bool], None] | None = None,
                 precheck: Callable[[Rig, object], str] | None = None) -> None:
        self.rig = rig
        self.precheck = precheck
        self.observer = observer
        self.law = law
        #: the friction estimates' positions in θ̂_f that the log carries
        self._fr_ix = _friction_index(law)
        self.ref = ref
        self.period_s = period_s
        self.sup = supervisor
        self.est = estimator
        self.x_home = np.asarray(x_home, dtype=float)
        self.log = log
        self.clock = clock
        self.velocity_fn = velocity_fn
        self.progress = progress
        self.progress_every = progress_every
        #: per-cycle timing columns (real-time clocks only; see log_columns)
        self.timing = bool(getattr(clock, "realtime", False)) and log is not None and (
            "cycle_us" in log.columns)
        self._t_wake = 0.0
        #: the cycle index the run ended at
        self._k = 0
        self._cycle: Cycle | None = None
        robot = law.robot
        self._extra = getattr(robot, "extra_log", None)

    def run(self, n_cycles: int) -> LoopResult:
        """Run up to n_cycles; always ends with the drives disabled and devices shut down.

        The start (:meth:`_start`), then the cycles (:meth:`_cycles`) until one of them
        returns a verdict, then the safe stop the verdict needs and the shutdown
        (:meth:`_finish`). A signal or an error anywhere before the stop becomes the
        verdict; nothing skips the stop.
        """
        result, self._k = LoopResult(0, None), 0
        cycle = self._cycle = self.cycle(self)
        verdict: Verdict | None = None
        try:
            verdict = self._start(cycle) or self._cycles(cycle, n_cycles)
        except KeyboardInterrupt as exc:
            result.interrupted = True
            if isinstance(exc, Terminated):
                result.signum = exc.signum
                verdict = Verdict.of("signal", f"terminated ({exc.signame}): safe stop")
            else:
                result.signum = int(signal.SIGINT)
                verdict = Verdict.of("signal", "interrupted (Ctrl-C): safe stop")
        except Exception as exc:  # noqa: BLE001 - nothing may skip the safe stop below
            verdict = Verdict.of("internal", f"internal error in the cycle: {exc!r}")
        finally:
            self._finish(result, verdict, cycle)
        state = cycle.state
        result.saturations = state.saturations if state is not None else 0
        return result

    def _start(self, cycle: Cycle) -> Verdict | None:
        """Activate the drives, run the precheck, anchor the estimator at the homing pose
        on the first encoder sample and start the clock; the verdict that ends the run
        before its first cycle, if one does."""
        rig, realtime = self.rig, bool(getattr(self.clock, "realtime", False))
        if realtime:
            # the clock's set-up (mlockall, gc) takes tens of ms: do it before the
            # drives are enabled, whose watchdog runs from activation on; the clock
            # is rebased to the first cycle after activation (below)
            self.clock.start()  # type: ignore[attr-defined]
        try:
            rig.activate()
        except HalError as exc:  # a drive that does not come up: nothing runs
            return Verdict.of("activate", f"activate: {exc}")
        if self.precheck is not None:
            if not realtime:
                self.clock.start()  # type: ignore[attr-defined]
            reason = self.precheck(rig, self.clock)
            if reason:
                return Verdict.of("precheck", reason)
        _, enc0 = rig.encoders.read(0.0)
        q_home = enc0.q if enc0 is not None else None
        verdict = None
        if q_home is None:
            verdict = Verdict("encoders", "no encoder sample at start")
        else:
            self.est.update(0.0, q_home, self.x_home, 0.0, self.law.theta_k0)
        if not realtime:
            self.clock.start()  # type: ignore[attr-defined]
        else:
            rebase = getattr(self.clock, "rebase", None)
            if rebase is not None:
                rebase()  # cycle 0 is now; the activation was not an overrun
        cycle.bind()
        return verdict

    def _cycles(self, cycle: Cycle, n_cycles: int) -> Verdict | None:
        """Cycles 0 … n_cycles − 1 on the clock (see :mod:`hal.cycle` for the steps),
        until a step returns a verdict. A real-time clock that skipped missed periods
        hands back the cycle to run next. ``cycle.k``: the cycle the run ended at."""
        sense, estimate, decide, check = cycle.sense, cycle.estimate, cycle.decide, cycle.check
        act, confirm, record = cycle.act, cycle.confirm, cycle.record
        wait_next = self.clock.wait_next  # type: ignore[attr-defined]
        dt, timing, perf_counter = self.period_s, self.timing, time.perf_counter
        k = 0
        self._t_wake = perf_counter()
        try:
            while k < n_cycles:
                t = k * dt
                verdict = sense(t) or estimate(t, k) or decide(t, k) or check(t) or act(t)
                if verdict is not None:
                    return verdict
                verdict = confirm()  # the command went out: the cycle is recorded
                record(t, k)
                k += 1
                if verdict is not None:
                    return verdict
                nk = wait_next(k)
                if timing:  # the wake-up time is only logged by real-time runs
                    self._t_wake = perf_counter()
                if nk is not None and nk > k:  # a real-time clock skipped missed periods
                    k = nk
            return None
        finally:
            self._k = k

    def _finish(self, result: LoopResult, verdict: Verdict | None, cycle: Cycle) -> None:
        """The safe stop ``verdict`` needs (none without one), then the shutdown, the
        clock's stop and the log's close, with SIGINT, SIGTERM and SIGHUP held off
        meanwhile: a second Ctrl-C must not cut them short. A signal held off is reported
        (and, if every cycle had run, recorded as a fault of the shutdown)."""
        k = result.cycles = self._k
        result.state = cycle.state
        dt = self.period_s
        with _signals_deferred() as interrupted:
            if verdict is not None:
                result.verdict = verdict
                result.faults.append(f"t={k * dt:.3f} s: {verdict.message}")
                result.stop_cycles = self._safe_stop(k, cycle.last_u,
                                                     verdict.stop is Stop.EMERGENCY,
                                                     cycle.x_est, cycle.state)
            try:
                self.rig.shutdown()
            finally:
                stop = getattr(self.clock, "stop", None)
                if stop is not None:
                    stop()  # a real-time clock re-enables gc, leaves SCHED_FIFO
                if self.log is not None:
                    self.log.close()
        if interrupted:
            result.interrupted = True
            if result.signum is None:
                result.signum = interrupted[0]
            if verdict is None:  # every cycle had run: the signal came during the shutdown
                sig = interrupted[0]
                what = ("interrupted (Ctrl-C)" if sig == signal.SIGINT
                        else f"terminated ({signal.Signals(sig).name})")
                result.faults.append(f"t={k * dt:.3f} s: {what} during the shutdown "
                                     "(every cycle had run)")

    def _safe_stop(self, k: int, last_u: list[float], emergency: bool = False,
                   x_est: object = None, state: LawState | None = None) -> int:
        """Ramp to the holding effort, then disable (an emergency stop disables at once,
        without the ramp). With brakes (a robot hanging on its cables) the brakes are
        commanded closed first and the holding effort, the statics of the last estimated
        pose, is kept for ``brake_cycles`` more periods before the disable. Returns the
        cycles it took."""
        rig, sup = self.rig, self.sup
        n = 0
        brakes = sup.cfg.brake_cycles > 0
        self.stop_hold_n: list[float] | None = None
        truth = rig.truth
        #: the true pose when the stop began and after each of its cycles (simulation)
        self.stop_trace: list[tuple[float, ...]] = []
        if truth is not None:
            with contextlib.suppress(Exception):
                self.stop_trace.append(tuple(truth()[0]))  # type: ignore[operator]
        try:
            t = k * self.period_s
            if brakes:
                # commanded before anything else: a brake takes its engage time to hold,
                # the ramp and the hold below keep the platform up meanwhile
                rig.drives.engage_brakes(t)
            if emergency:
                rig.drives.emergency_stop()
                return 0
            theta_k = state.theta_k if state is not None else None
            theta_m = state.theta_m if state is not None else None
            hold = sup.stop_hold(x_est, theta_k, theta_m)  # type: ignore[arg-type]
            self.stop_hold_n = hold
            steps = sup.safe_stop_profile(last_u, hold)
            if brakes:
                steps += [steps[-1]] * sup.cfg.brake_cycles
            for u in steps:
                t = (k + n) * self.period_s
                rig.drives.write(t, np.asarray(u))
                self._log_stop_row(t, k + n, list(u))
                n += 1
                self.clock.wait_next(k + n)  # type: ignore[attr-defined]
                if truth is not None:
                    self.stop_trace.append(tuple(truth()[0]))  # type: ignore[operator]
        except Exception:  # the drives are disabled below whatever went wrong here
            rig.drives.emergency_stop()
        finally:
            rig.drives.deactivate()
        return n

    @property
    def _held(self) -> tuple | None:
        """The last logged cycle's (x_est, err, cmd, state, q), held for the stop's rows."""
        return self._cycle.held if self._cycle is not None else None

    def _log_stop_row(self, t: float, k: int, u: list[float]) -> None:
        """One row of the safe-stop ramp: the tensions sent, the rest held from the last
        cycle (the loop no longer reads the sensors), so the log shows every command."""
        held = self._held
        if self.log is None or held is None or self.log.closed:
            return
        x_est, err, cmd, state, q = held
        try:
            self._log_row(t, x_est, min(k, len(self.ref[0]) - 1), err, cmd, u, state, q,
                          self.rig.truth, stopping=True)
        except Exception:  # noqa: BLE001 - logging never stops the safe stop
            pass

    def _log_row(self, t, x_est, k, err, cmd, u, state, q, truth,  # noqa: ANN001
                 stopping: bool = False) -> None:
        xt = truth()[0] if truth is not None else (math.nan,) * len(x_est)
        extra = self._extra(q) if self._extra is not None else ()
        timing: tuple[float, ...] = ()
        if self.timing:
            late = float(getattr(self.clock, "last_late_s", 0.0))
            timing = (1e6 * late, 1e6 * (time.perf_counter() - self._t_wake))
        fric = tuple(state.theta_f[i] for i in self._fr_ix) if self._fr_ix else ()
        row = (t, *x_est, *self.ref[0][k], *err, *cmd.nu, *u, *state.theta_k, *state.theta_m, *q,
               *extra, *xt, cmd.saturated, cmd.feasible, *fric, *timing)
        self.log.write(row)  # type: ignore[union-attr]
        if self.observer is not None:
            self.observer(row, stopping)
