"""The polarity and plausibility check: a small effort step on each drive in turn.

Run by ``paradapt home`` and by ``paradapt run`` right after the drives are enabled and
before the trajectory starts (``startup.polarity_check``). For each drive ``i`` in turn,
starting from the holding efforts:

1. a pulse of ``+δ`` on drive ``i`` for ``n`` periods, then the *counter-pulse* (the
   non-negative efforts on the other drives whose wrench cancels ``δ`` on drive ``i``
   in the nominal model, :func:`scipy.optimize.nnls`) for ``2n`` periods, then ``+δ``
   on drive ``i`` for ``n`` periods: in the nominal model the platform ends where it
   started, at rest, and is furthest away after ``2n`` periods;
2. the largest motion of drive ``i``'s actuator while drive ``i`` alone is stepped
   (the first ``n`` periods and :data:`LATENCY_CYCLES` more), less the drift (a constant
   acceleration fitted to a window of holding efforts just before, carried on), is
   compared with what the nominal model predicts (the simulator's integrator run with
   the *nominal* parameters): its sign must agree, its size be within a factor
   :data:`SIZE_FACTOR` of the prediction.

The holding efforts of the check are the nominal statics at the homing pose (the
safety hold plus the least non-negative extra that cancels the platform's acceleration,
reached by a :data:`RAMP_CYCLES` ramp from the efforts the drives were enabled at).
Before the first step the platform must stay held: an acceleration that points the way
the model predicts for one drive's effort acting reversed (for a cable: no tension at
all), at least half as large, refuses the run naming that drive; a winch mounted the
other way lets the platform go at once, which would swamp the steps' small motions.

``δ`` is at most :data:`STEP_N` (2 N, 2.5 % of the 80 N rating; for revolute actuators
2 % of their rating), and within the efforts' limits; ``n`` is the shortest of 10, 20, 40,
80 ms for which the predicted own motion is at least :data:`MIN_MOTION_M` (0.2 mm; 2 mrad
for revolute actuators), so that the platform moves a few tenths of a millimetre.

A cable's length shortens when its tension rises; a wrong sign means the drive's encoder
or its effort is reversed (``robot.drives[i].direction``); no motion at all (a winch
mounted the other way pays its cable out: the cable goes slack and no step acts) or a
motion far from the prediction means a scale (gear, encoder resolution, drum radius) or
the wiring is wrong. Either refuses the run naming the drive (exit 3: the drives were
enabled for the check; docs/hardware/drive-checks.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: the largest step, N (cable) or N·m (revolute, as a fraction of the rating below)
STEP_N = 2.0
STEP_FRACTION_REVOLUTE = 0.02
#: the smallest predicted own motion a step must produce, m (or rad for revolute)
MIN_MOTION_M = 2e-4
MIN_MOTION_RAD = 2e-3
#: the measured own motion must be within this factor of the predicted one
SIZE_FACTOR = 2.0
#: pulse lengths tried, periods at 1 kHz (scaled by the rate)
#: cycles of holding efforts allowed before the first encoder sample after the enable
WARMUP_CYCLES = 50
#: feedback latency allowed for, periods (a TPDO/feedback answers the previous SYNC)
LATENCY_CYCLES = 2
#: periods of the ramp from the enable's holding efforts to the statics
RAMP_CYCLES = 20
PULSE_S = (0.002, 0.005, 0.01, 0.02, 0.04, 0.08)


@dataclass
class DriveStep:
    """What one drive's step was and did."""

    drive: int  # 1-based
    step: float
    pulse_s: float
    predicted: float
    measured: float
    ok: bool
    reason: str = ""


@dataclass
class PolarityReport:
    """The check's outcome: '' or the reason it refused, and every drive's figures."""

    fault: str = ""
    steps: list[DriveStep] = field(default_factory=list)
    #: the clock's cycle after the check (the next one the caller may use)
    k_end: int = 0

    def as_dict(self) -> dict[str, Any]:
        return {"fault": self.fault, "steps": [dict(vars(s)) for s in self.steps]}


def enabled(setting: Any, rig: Any) -> bool:
    """Whether the check runs: ``auto`` = on for real drives (a rig without a simulated
    truth), off for simulated ones (no wiring to get wrong; ``true`` runs it there too,
    e.g. with ``sim.reversed_drives``, and it then shifts the plant's time by its length)."""
    if setting == "auto":
        return getattr(rig, "truth", None) is None
    return bool(setting)


class _Model:
    """The nominal model's prediction of a sequence of efforts from rest at home."""

    def __init__(self, b: Any, hold: np.ndarray) -> None:
        from sim_backend.plant import Plant

        self.b = b
        self.hold = hold
        self.params = b.robot.nominal_parameters()
        self._plant = lambda: Plant(b.robot, self.params, b.x_home,
                                    substep_s=b.scenario.plant_substep_s)
        x = np.asarray(b.x_home, dtype=float)
        z = np.zeros_like(x)
        a0 = np.asarray(b.robot.forward_dynamics(x, z, hold, self.params), dtype=float)
        m = len(hold)
        self.accel = np.stack([np.asarray(b.robot.forward_dynamics(
            x, z, hold + np.eye(m)[j], self.params), dtype=float) - a0 for j in range(m)], axis=1)

    def counter(self, i: int, step: float) -> np.ndarray | None:
        """Non-negative extra efforts on the other drives cancelling ``step`` on ``i``."""
        from scipy.optimize import nnls

        m = self.accel.shape[1]
        others = [j for j in range(m) if j != i]
        target = -self.accel[:, i] * step
        sol, res = nnls(self.accel[:, others], target)
        if res > 1e-6 * max(1e-12, float(np.linalg.norm(target))):
            return None
        out = np.zeros(m)
        out[others] = sol
        return out

    def simulate(self, efforts: Sequence[np.ndarray], dt: float) -> np.ndarray:
        """Actuator positions before and after each period of the efforts, (len + 1, m)."""
        p = self._plant()
        out = [np.asarray(p.actuator_positions(), dtype=float)]
        for u in efforts:
            p.set_efforts(u)
            p.advance(dt)
            out.append(np.asarray(p.actuator_positions(), dtype=float))
        return np.stack(out)


def _extreme(dev: np.ndarray) -> float:
    """The deviation of largest size (with its sign)."""
    return float(dev[int(np.argmax(np.abs(dev)))])


def _pulse(hold: np.ndarray, i: int, step: float, counter: np.ndarray | None,
           n: int) -> list[np.ndarray]:
    up = hold.copy()
    up[i] += step
    back = hold + counter if counter is not None else hold.copy()
    return [up] * n + [back] * (2 * n) + [up] * n if counter is not None else [up] * n + [hold] * n


@dataclass
class Plan:
    """The steps, worked out from the nominal model before the drives are enabled (the
    model's integration takes longer than a drive's watchdog)."""

    hold: np.ndarray
    hi: np.ndarray
    lo: np.ndarray
    revolute: bool
    #: per drive: (step, n periods, the efforts of the pulse, the predicted own motion)
    steps: list[tuple[float, int, list[np.ndarray], float]]
    fault: str = ""
    #: per drive: the least-squares quadratic over the drift window, as a matrix that
    #: maps the window's samples to the drift carried on over the measurement (matrix
    #: products in the cycle: no fitting routine's first-call cost under a watchdog)
    drift_maps: list[np.ndarray] = field(default_factory=list)
    #: the holding window before the first step: its length (periods), the map of its
    #: samples to a fitted acceleration (per s²), and per drive the actuators'
    #: acceleration the nominal model predicts when that drive's effort acts reversed
    #: (a cable: none at all)
    hold_cycles: int = 0
    accel_map: np.ndarray = field(default_factory=lambda: np.zeros(0))
    reversed_accel: list[np.ndarray] = field(default_factory=list)
    #: the efforts the drives were enabled at (the check ramps from them to ``hold``)
    enable_hold: np.ndarray = field(default_factory=lambda: np.zeros(0))


def plan(b: Any, hold: Sequence[float] | np.ndarray,
         limits: tuple[Sequence[float], Sequence[float]] | None = None) -> Plan:
    """Each drive's step, pulse and predicted motion (no device touched)."""
    dt = float(b.period_s)
    hold_v = np.asarray(hold, dtype=float)
    m = len(hold_v)
    sup = b.supervisor.cfg
    lo, hi = limits if limits is not None else (sup.limit_lo, sup.limit_hi)
    lo_v = np.asarray(lo, dtype=float) * np.ones(m)
    hi_v = np.minimum(np.asarray(hi, dtype=float), np.asarray(sup.rating, dtype=float))
    revolute = b.robot.actuator_kind != "cable"
    # the check's holding efforts: the nominal statics at the homing pose (the safety
    # hold plus the least non-negative extra that cancels the platform's acceleration)
    from scipy.optimize import nnls

    model0 = _Model(b, hold_v)
    a0 = np.asarray(b.robot.forward_dynamics(np.asarray(b.x_home, dtype=float),
                                             np.zeros(len(b.x_home)), hold_v, model0.params))
    extra, _res = nnls(model0.accel, -a0)
    hold_v = np.clip(hold_v + extra, lo_v, hi_v)
    model = _Model(b, hold_v)
    out = Plan(hold_v, hi_v, lo_v, revolute, [], enable_hold=np.asarray(hold, dtype=float))
    need = MIN_MOTION_RAD if revolute else MIN_MOTION_M
    for i in range(m):
        rating = float(sup.rating[i])
        step = min(STEP_FRACTION_REVOLUTE * rating if revolute else STEP_N,
                   float(hi_v[i] - hold_v[i]))
        if step <= 0:
            out.fault = (f"polarity check: drive {i + 1} holds {hold_v[i]:g} at its upper "
                         f"limit {hi_v[i]:g}: no room for a step")
            return out
        counter = model.counter(i, step)
        if counter is not None:
            room = hi_v - hold_v
            worst = float(np.max(np.where(counter > 0, counter / np.maximum(room, 1e-12), 0.0)))
            if worst > 1.0:  # scale the whole pulse into the limits
                step /= worst
                counter = counter / worst
        n = 1
        pred = 0.0
        seq: list[np.ndarray] = []
        for pulse_s in PULSE_S:
            n = max(1, int(round(pulse_s / dt)))
            seq = _pulse(hold_v, i, step, counter, n)
            q_step = model.simulate(seq[: n + LATENCY_CYCLES], dt)
            q_hold = model.simulate([hold_v] * (n + LATENCY_CYCLES), dt)
            pred = _extreme(q_step[:, i] - q_hold[:, i])
            if abs(pred) >= need:
                break
        out.steps.append((step, n, seq, pred))
        t_b = np.arange(3 * n + 1, dtype=float)
        design = np.stack([np.ones_like(t_b), t_b, t_b ** 2], axis=1)
        t_p = t_b[-1] + np.arange(n + LATENCY_CYCLES + 1, dtype=float)
        ext = np.stack([np.ones_like(t_p), t_p, t_p ** 2], axis=1)
        out.drift_maps.append((ext - ext[0]) @ np.linalg.pinv(design))
    w = 3 * out.steps[0][1] if out.steps else 0
    if w >= 3:
        t_w = np.arange(w + 1, dtype=float)
        design = np.stack([np.ones_like(t_w), t_w, t_w ** 2], axis=1)
        out.hold_cycles = w
        out.accel_map = 2.0 / dt ** 2 * np.linalg.pinv(design)[2]
        q_hold = model.simulate([hold_v] * w, dt)
        for j in range(m):
            u = hold_v.copy()
            u[j] = -hold_v[j]
            out.reversed_accel.append(out.accel_map @ (model.simulate([u] * w, dt) - q_hold))
    return out


def check(b: Any, rig: Any, clock: Any, pl: Plan, *, k0: int = 0) -> PolarityReport:
    """Step each drive of ``rig`` (enabled, holding ``pl.hold``) in turn; see the module doc.

    Args:
        b: the built scenario (its period).
        rig: the enabled rig.
        clock: the loop's clock (``wait_next``); its cycles are counted from ``k0``.
        pl: the steps (:func:`plan`, made before the drives were enabled).

    Returns:
        the report; ``fault`` names the first drive that failed, with the figures;
        ``k_end`` the clock's next cycle.
    """
    state = {"k": k0}
    report = _check(b, rig, clock, pl, state)
    report.k_end = state["k"]
    return report


def _check(b: Any, rig: Any, clock: Any, pl: Plan, state: dict[str, int]) -> PolarityReport:
    from hal.base import Status

    dt = float(b.period_s)
    hold_v, hi_v, lo = pl.hold, pl.hi, pl.lo
    revolute = pl.revolute
    report = PolarityReport(fault=pl.fault)
    if pl.fault:
        return report
    t_of: Callable[[int], float] = lambda kk: kk * dt  # noqa: E731

    def run(efforts: Sequence[np.ndarray]) -> np.ndarray | str:
        """Write the efforts, one per period; the positions read before each and after
        the last, (len + 1, m) (a sample that is not fresh repeats the last one)."""
        qs: list[np.ndarray] = []
        last = held.get("q")
        for u in [*efforts, None]:
            kk = state["k"]
            st, enc = rig.encoders.read(t_of(kk))
            if st in (Status.ERROR, Status.FAULT):
                return f"encoders: {rig.encoders.fault or st.value}"
            if enc is not None and st is Status.OK:
                last = held["q"] = np.asarray(enc.q, dtype=float)
            if last is None:
                return "no encoder feedback during the polarity check"
            qs.append(last)
            if u is None:
                break
            if rig.drives.write(t_of(kk), np.clip(u, lo, hi_v)) is not Status.OK:
                return f"drives: {rig.drives.fault or 'write failed'}"
            kk += 1
            nk = clock.wait_next(kk)
            state["k"] = nk if nk is not None and nk > kk else kk
        return np.stack(qs)

    held: dict[str, np.ndarray] = {}
    for _ in range(WARMUP_CYCLES):  # the first feedback after the enable
        kk = state["k"]
        st, enc = rig.encoders.read(t_of(kk))
        if st in (Status.ERROR, Status.FAULT):
            report.fault = f"polarity check: encoders: {rig.encoders.fault or st.value}"
            return report
        if enc is not None and st is Status.OK:
            held["q"] = np.asarray(enc.q, dtype=float)
            break
        if rig.drives.write(t_of(kk), pl.enable_hold) is not Status.OK:
            report.fault = f"polarity check: drives: {rig.drives.fault or 'write failed'}"
            return report
        nk = clock.wait_next(kk + 1)
        state["k"] = nk if nk is not None and nk > kk + 1 else kk + 1
    ramp = run([pl.enable_hold + (hold_v - pl.enable_hold) * (j + 1) / RAMP_CYCLES
                for j in range(RAMP_CYCLES)])
    if isinstance(ramp, str):
        report.fault = f"polarity check: {ramp}"
        return report
    if pl.hold_cycles:
        # held still? a drive whose effort acts reversed (a cable: pulls nothing) lets
        # the platform go at once, faster than any step would show
        still = run([hold_v] * pl.hold_cycles)
        if isinstance(still, str):
            report.fault = f"polarity check: {still}"
            return report
        acc = pl.accel_map @ still
        for j, pat0 in enumerate(pl.reversed_accel):
            size = float(np.linalg.norm(pat0))
            if size <= 0:
                continue
            # the effort reversed alone, or the whole winch (its count reversed too)
            flipped = pat0.copy()
            flipped[j] = -flipped[j]
            along, pat = max((float(acc @ p) / size, p) for p in (pat0, flipped))
            if along >= 0.5 * size and along >= 0.9 * float(np.linalg.norm(acc)):
                unit = "rad/s²" if revolute else "m/s²"
                report.fault = (
                    f"polarity check: drive {j + 1}: the platform is not held by the "
                    f"statics efforts: the actuators accelerate at "
                    f"{np.round(acc, 3).tolist()} {unit}, as the model predicts when drive "
                    f"{j + 1}'s effort acts reversed ({np.round(pat, 3).tolist()} {unit}): a "
                    "winch mounted the other way pays its cable out (robot.drives"
                    f"[{j}].direction), or its cable is slack; the run is refused")
                return report
    need = MIN_MOTION_RAD if revolute else MIN_MOTION_M
    for i, (step, n, seq, pred) in enumerate(pl.steps):
        # the drift under the holding efforts just before, over as long as the pulse
        base = run([hold_v] * (3 * n))
        if isinstance(base, str):
            report.fault = f"polarity check, drive {i + 1}: {base}"
            return report
        pulse = run(seq + [hold_v] * n)
        if isinstance(pulse, str):
            report.fault = f"polarity check, drive {i + 1}: {pulse}"
            return report
        # the drift as a constant acceleration fitted to the window before, carried on
        # (measured only while drive i alone is stepped, and a feedback latency after:
        # the counter-pulse that follows moves the platform the other way, and would
        # make a cable whose own step did nothing look right)
        drift = pl.drift_maps[i] @ base[:, i]
        dev = pulse[: n + LATENCY_CYCLES + 1, i] - pulse[0, i] - drift
        meas = _extreme(dev)
        unit, scale = ("mrad", 1e3) if revolute else ("mm", 1e3)
        eff = "N·m" if revolute else "N"
        ok = True
        reason = ""
        if abs(pred) < need / 4:
            ok, reason = False, (f"the model predicts only {pred * scale:+.3f} {unit} for a "
                                 f"{step:g} {eff} step: too small to check")
        elif np.sign(meas) != np.sign(pred) and abs(meas) > abs(pred) / SIZE_FACTOR:
            ok, reason = False, (f"a {step:+.2g} {eff} step moved actuator {i + 1} by "
                                 f"{meas * scale:+.3f} {unit}; the model predicts "
                                 f"{pred * scale:+.3f} {unit}: the wrong sign, its encoder or "
                                 f"its effort is reversed (robot.drives[{i}].direction)")
        elif not abs(pred) / SIZE_FACTOR <= abs(meas) <= abs(pred) * SIZE_FACTOR or np.sign(
                meas) != np.sign(pred):
            ok, reason = False, (f"a {step:+.2g} {eff} step moved actuator {i + 1} by "
                                 f"{meas * scale:+.3f} {unit}; the model predicts "
                                 f"{pred * scale:+.3f} {unit} (allowed: the same sign, within "
                                 f"x{SIZE_FACTOR:g}): no effect (a winch mounted the other way "
                                 "pays its cable out), or a wrong scale (gear, encoder "
                                 "resolution, drum radius)")
        report.steps.append(DriveStep(i + 1, step, n * dt, pred, meas, ok, reason))
        if not ok:
            report.fault = f"polarity check: drive {i + 1}: {reason}; the run is refused"
            return report
    return report
