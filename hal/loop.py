"""The fixed-rate control loop.

One cycle: read encoders and tracker → supervise inputs → estimate X between camera
samples → law update → supervise and clip the command → write the drives → log.
Nothing in a cycle raises: backend statuses and law errors become faults, and a
fault runs the supervisor's safe stop (ramp to the holding effort within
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
import operator
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from control.estimation import TaskEstimator
from control.laws import Law, LawState
from control.types import Measurement, Reference
from hal.base import Rig, Status
from hal.errors import HalError
from hal.runlog import RunLog
from hal.supervisor import Supervisor


class _Abort(Exception):
    """Ends the run early with ``fault`` already set (internal to :meth:`ControlLoop.run`)."""


def is_emergency(reason: str) -> bool:
    """An emergency stop disables at once (no ramp): e-stop requests and a drive that
    already latched ESTOP."""
    return "emergency stop" in reason or "ESTOP" in reason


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
    cols = ["t_s"]
    cols += [f"{a}_{unit}" for a in ax]
    cols += [f"{a}_d_{unit}" for a in ax]
    cols += [f"e_{a}_{unit}" for a in ax]
    cols += [f"nu_{a}_{unit}_per_s" for a in ax]
    cols += [f"u{i + 1}_{eff}" for i in range(robot.m)]
    cols += [f"est_{p}" for p in robot.kin_names + robot.dyn_names]
    cols += [f"q{i + 1}_{qunit}" for i in range(robot.m)]
    cols += [f"{name}_m" for name in getattr(robot, "extra_log_names", ())]
    cols += [f"{a}_true_{unit}" for a in ax]
    cols += ["saturated", "feasible"]
    if timing:
        cols += ["late_us", "cycle_us"]
    return cols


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
    """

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
        #: the last logged cycle's (x_est, err, cmd, state, q), held for the stop's rows
        self._held: tuple | None = None
        robot = law.robot
        self._extra = getattr(robot, "extra_log", None)

    def run(self, n_cycles: int) -> LoopResult:
        """Run up to n_cycles; always ends with the drives disabled and devices shut down."""
        rig, law, sup, est = self.rig, self.law, self.sup, self.est
        dt = self.period_s
        xs, xds, xdds = self.ref
        truth = rig.truth
        result = LoopResult(0, None)
        state: LawState | None = None
        last_u: list[float] = list(sup.cfg.hold)
        fault = ""
        k = 0
        x_est = None
        realtime = bool(getattr(self.clock, "realtime", False))
        try:
            if realtime:
                # the clock's set-up (mlockall, gc) takes tens of ms: do it before the
                # drives are enabled, whose watchdog runs from activation on; the clock
                # is rebased to the first cycle after activation (below)
                self.clock.start()  # type: ignore[attr-defined]
            try:
                rig.activate()
            except HalError as exc:  # a drive that does not come up: nothing runs
                fault = f"activate: {exc}"
                raise _Abort from None
            if self.precheck is not None:
                if not realtime:
                    self.clock.start()  # type: ignore[attr-defined]
                fault = self.precheck(rig, self.clock)
                if fault:
                    raise _Abort
            _, enc0 = rig.encoders.read(0.0)
            q_home = enc0.q if enc0 is not None else None
            if q_home is None:
                fault = "no encoder sample at start"
            else:
                est.update(0.0, q_home, self.x_home, 0.0, law.theta_k0)
            if not realtime:
                self.clock.start()  # type: ignore[attr-defined]
            else:
                rebase = getattr(self.clock, "rebase", None)
                if rebase is not None:
                    rebase()  # cycle 0 is now; the activation was not an overrun
            last_cap: float | None = 0.0
            # the cycle's calls, bound once (attribute look-ups are a fair part of a
            # lockstep cycle; the objects do not change during a run)
            ok, bad = Status.OK, (Status.ERROR, Status.FAULT)
            read_enc, read_trk = rig.encoders.read, rig.tracker.read
            write_drives, fault_bits = rig.drives.write, rig.drives.fault_bits
            check_encoders, check_camera = sup.check_encoders, sup.check_camera
            check_state, check_command = sup.check_state, sup.check_command
            limit, check_feasible, check_drives = sup.limit, sup.check_feasible, sup.check_drives
            measured = getattr(rig.drives, "measured_effort", None)
            check_slack = sup.check_slack if sup.cfg.slack_n and measured is not None else None
            est_update, law_update = est.update, law.update
            velocity_fn, progress, every = self.velocity_fn, self.progress, self.progress_every
            log_row = self._log_row if self.log is not None else None
            wait_next = self.clock.wait_next  # type: ignore[attr-defined]
            sub = operator.sub
            timing = self.timing
            self._t_wake = time.perf_counter()
            while not fault and k < n_cycles:
                t = k * dt
                es, enc = read_enc(t)
                ts_, trk = read_trk(t)
                q = enc.q if enc is not None else None
                fault = check_encoders(es is ok, q)
                if not fault and es in bad:
                    fault = f"encoders: {rig.encoders.fault or es.value}"
                if ts_ is ok:
                    cam_x = trk.x  # type: ignore[union-attr]
                    last_cap = cam_t = trk.t_capture  # type: ignore[union-attr]
                else:
                    cam_x = cam_t = None
                if not fault and ts_ in bad:
                    fault = f"tracker: {rig.tracker.fault or ts_.value}"
                fault = fault or check_camera(t, last_cap, cam_x)
                if fault or q is None:
                    break
                theta_k = state.theta_k if state is not None else law.theta_k0
                try:
                    x_est = est_update(t, q, cam_x, cam_t, theta_k)
                except (ValueError, ArithmeticError) as exc:
                    fault = f"estimator: {exc}"
                    break
                xk = xs[k]
                r = Reference(xk, xds[k], xdds[k])
                err = tuple(map(sub, x_est, xk))
                fault = check_state(x_est, err)
                if fault:
                    break
                meas = Measurement(t, x_est, q,  # type: ignore[arg-type]
                                   velocity_fn() if velocity_fn else None)
                try:
                    if state is None:
                        state = law.init_state(t, dt, meas, r)
                    cmd, state = law_update(t, dt, meas, r, state)
                except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
                    fault = f"controller: {exc}"
                    break
                fault = check_command(cmd)  # cond(Ĵᵀ), reported by the law
                if fault:
                    break
                u, reason = limit(cmd.u)
                reason = reason or check_feasible(bool(cmd.feasible))
                if reason:
                    fault = reason
                    break
                if write_drives(t, u) is not ok:  # type: ignore[arg-type]
                    fault = f"drives: {rig.drives.fault or 'write failed'}"
                    break
                fault = check_drives(fault_bits())
                if check_slack is not None and not fault:
                    fault = check_slack(measured())  # type: ignore[misc]
                last_u = u
                if log_row is not None:
                    log_row(t, x_est, k, err, cmd, u, state, q, truth)
                    self._held = (x_est, err, cmd, state, q)
                if progress and k % every == 0:
                    progress(k, t, err, u)
                k += 1
                if fault:
                    break
                nk = wait_next(k)
                if timing:  # the wake-up time is only logged by real-time runs
                    self._t_wake = time.perf_counter()
                if nk is not None and nk > k:  # a real-time clock skipped missed periods
                    k = nk
        except _Abort:
            pass
        except KeyboardInterrupt as exc:
            result.interrupted = True
            if isinstance(exc, Terminated):
                result.signum = exc.signum
                fault = f"terminated ({exc.signame}): safe stop"
            else:
                result.signum = int(signal.SIGINT)
                fault = "interrupted (Ctrl-C): safe stop"
        except Exception as exc:  # noqa: BLE001 - nothing may skip the safe stop below
            fault = f"internal error in the cycle: {exc!r}"
        finally:
            result.cycles = k
            result.state = state
            # a second Ctrl-C (or a SIGTERM) must not cut the safe stop, the shutdown or
            # the log short
            with _signals_deferred() as interrupted:
                if fault:
                    result.faults.append(f"t={k * dt:.3f} s: {fault}")
                    result.stop_cycles = self._safe_stop(k, last_u, is_emergency(fault),
                                                         x_est, state)
                try:
                    rig.shutdown()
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
                if not fault:  # every cycle had run: the signal came during the shutdown
                    sig = interrupted[0]
                    what = ("interrupted (Ctrl-C)" if sig == signal.SIGINT
                            else f"terminated ({signal.Signals(sig).name})")
                    result.faults.append(f"t={k * dt:.3f} s: {what} during the shutdown "
                                         "(every cycle had run)")
        result.saturations = state.saturations if state is not None else 0
        return result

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
        row = (t, *x_est, *self.ref[0][k], *err, *cmd.nu, *u, *state.theta_k, *state.theta_m, *q,
               *extra, *xt, cmd.saturated, cmd.feasible, *timing)
        self.log.write(row)  # type: ignore[union-attr]
        if self.observer is not None:
            self.observer(row, stopping)
