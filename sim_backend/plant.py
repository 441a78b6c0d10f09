"""The simulated plant: the robot's dynamics (1) with its true parameters.

Integrated at a fixed step ``substep_s`` finer than the control period, with the
actuator effort held (zero-order hold) over the period: by velocity Verlet (one
acceleration evaluation a step, symplectic, second order) for robots whose
acceleration does not depend on the velocity (``robot.accel_uses_velocity`` False:
Kamal-ol-molk, C = 0 and F_v = 0), by classical RK4 otherwise. Cable tensions can only
pull: they are clipped to [0, rating] at the drum before they act.

Holding brakes (:meth:`Plant.command_brakes`): each drum may carry a spring-applied brake
that closes :data:`BRAKE_CLOSE_S` after it is commanded closed (and opens at once when
released). A closed brake holds its drum: the cable length is locked where it was when
the brake closed. With every drum locked the rigid cables fix the platform: it stays at
the pose the locked lengths give (their least-squares pose, found once by Gauss-Newton
from the pose where the last brake closed) at rest. While only some drums are locked, a
locked cable acts as a stiff spring-damper on its locked length
(:data:`BRAKED_CABLE_STIFFNESS_N_PER_M`, critically damped, tension only) beside the
driven cables, integrated by RK4 in :data:`BRAKED_SUBSTEP_S` steps. What it does not
model: brake slip under overload, the cable's own elasticity while the drum is driven.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from control.robots.base import ParameterSet, RobotModel
from control.types import Vector

#: time from the command to close a holding brake until it holds, s: spring-applied
#: servo-motor brakes close in 10–40 ms (data-sheet "engage time"); 20 ms is mid-range
BRAKE_CLOSE_S = 0.02
#: axial stiffness of a cable whose drum is locked, N/m: EA/L of a 6 mm Dyneema or steel
#: cable (EA ≈ 1 MN) a few metres long
BRAKED_CABLE_STIFFNESS_N_PER_M = 2.0e5
#: integration step while some (not all) drums are locked, s (the stiff cable's period
#: is ≥ 10 ms for platforms of a few kg and more; RK4 at 0.5 ms resolves it)
BRAKED_SUBSTEP_S = 5e-4



def period_substeps(dt_s: float, substep_s: float) -> tuple[float, int, float]:
    """(dt_s, steps, h): a period of ``dt_s`` split into the fewest equal steps h no longer
    than ``substep_s`` (a rounding margin of 1e-9 steps). Every plant caches it for the
    period it is stepped with."""
    steps = max(1, math.ceil(dt_s / substep_s - 1e-9))
    return dt_s, steps, dt_s / steps

class Plant:
    """Implements the ``PlantPort`` the simulated firmware drives.

    Args:
        robot: model; ``robot.accel_function(params)`` is used when it exists
            (scalar fast path), else ``robot.forward_dynamics``.
        params: the true parameters.
        x0, xdot0: initial task position and velocity.
        substep_s: the integration step, s (fixed; a period is split into
            ceil(period/substep_s) equal steps).
    """

    def __init__(self, robot: RobotModel, params: ParameterSet, x0: Vector,
                 xdot0: Vector | None = None, substep_s: float = 5e-4) -> None:
        if not (substep_s > 0):
            raise ValueError(f"plant substep_s={substep_s!r} must be > 0 s")
        self.robot = robot
        self.params = params
        self.n = robot.n
        self.x = tuple(float(v) for v in x0)
        self.xdot = tuple(float(v) for v in (xdot0 if xdot0 is not None else [0.0] * self.n))
        self.substep_s = substep_s
        self.t = 0.0
        self._u = tuple(0.0 for _ in range(robot.m))
        self._lo = tuple(float(v) for v in robot.effort_min)
        self._hi = tuple(float(v) for v in robot.effort_max)
        self._accel = self._make_accel()
        self.method = "rk4" if getattr(robot, "accel_uses_velocity", True) else "verlet"
        self._a_last: tuple[float, ...] | None = None
        # a compiled multi-step integrator when the robot offers one (ARAS-Diamond with
        # numba): the same RK4 arithmetic, one call a period instead of 4 per substep
        adv = getattr(robot, "advance_function", None)
        self._adv = adv(params) if (adv is not None and self.method == "rk4" and self.n == 2
                                    and robot.m == 2) else None
        ik = getattr(robot, "actuator_function", None)
        self._ik = ik(params) if ik is not None else None
        # a robot's whole-period velocity Verlet (Kamal-ol-molk: one call a period, the
        # arithmetic of _verlet2 with its accel_function inlined)
        vf = getattr(robot, "verlet_function", None)
        self._verlet = (vf(params) if vf is not None and self.method == "verlet"
                        and self.n == 2 and robot.m == 3 else None)
        self._steps_for: tuple[float, int, float] = (math.nan, 1, 0.0)  # (dt, steps, h)
        #: an external wrench to apply from a time on (schedule_wrench), or None
        self._wext_at: tuple[float, np.ndarray] | None = None
        #: (x, actuator positions at x) when the compiled period gave them with x (the
        #: ARAS-Diamond's): valid while self.x is that very tuple
        self._q_at: tuple[tuple[float, ...], tuple[float, ...]] | None = None
        m = robot.m
        #: per drum: brake commanded closed; time left until it holds (s, inf: open)
        self._brake_cmd = [False] * m
        self._brake_left = [math.inf] * m
        #: per drum: the locked actuator length (m), None while the drum turns
        self.locked: list[float | None] = [None] * m
        self._frozen = False

    # brakes --------------------------------------------------------------------------
    def command_brakes(self, closed: Sequence[bool]) -> None:
        """Command each drum's holding brake closed (True) or released (False). A brake
        commanded closed holds :data:`BRAKE_CLOSE_S` later; a released one opens now."""
        if len(closed) != len(self._brake_cmd):
            raise ValueError(f"{len(closed)} brake commands for {len(self._brake_cmd)} drums")
        for i, c in enumerate(closed):
            c = bool(c)
            if c and not self._brake_cmd[i]:
                self._brake_left[i] = BRAKE_CLOSE_S
            elif not c:
                self._brake_left[i] = math.inf
                if self.locked[i] is not None:
                    self.locked[i] = None
                    self._frozen = False
            self._brake_cmd[i] = c

    @property
    def brakes_closed(self) -> list[bool]:
        """Per drum: its brake holds (the cable length is locked)."""
        return [v is not None for v in self.locked]

    def _brake_timers(self, dt_s: float) -> float:
        """Count the closing brakes down by up to dt_s; returns the time until the next
        brake closes within dt_s (dt_s when none does), closing it."""
        step = dt_s
        for i, left in enumerate(self._brake_left):
            if self._brake_cmd[i] and self.locked[i] is None and left < step:
                step = max(left, 0.0)
        for i in range(len(self._brake_left)):
            if self._brake_cmd[i] and self.locked[i] is None:
                self._brake_left[i] -= step
                if self._brake_left[i] <= 1e-12:
                    self.locked[i] = self._lock_length(i)
        return step

    def _lock_length(self, i: int) -> float:
        """The length drum i's cable is locked at when its brake holds (the rigid plant's
        actuator position)."""
        return float(self.actuator_tuple()[i])

    def _advance_braked(self, dt_s: float) -> None:
        """advance() while a brake closes or holds (see the module docstring)."""
        done = 0.0
        while done < dt_s - 1e-12:
            pending = any(c and lk is None for c, lk in zip(self._brake_cmd, self.locked,
                                                            strict=True))
            step = self._brake_timers(dt_s - done) if pending else dt_s - done
            if step > 0:
                if all(v is not None for v in self.locked):
                    self._hold_locked()
                elif any(v is not None for v in self.locked):
                    self._advance_springs(step)
                else:
                    self._advance_free(step)
                self.t += step
                done += step
            if all(v is not None for v in self.locked):
                self._hold_locked()

    def _advance_free(self, dt_s: float) -> None:
        """The ordinary integration over dt_s (no drum locked yet)."""
        t0 = self.t
        self._steps_for = (math.nan, 1, 0.0)
        self._advance_unbraked(dt_s)
        self.t = t0  # the caller keeps the time

    def _hold_locked(self) -> None:
        """Every drum locked: the platform at rest where the locked lengths put it."""
        if self._frozen:
            return
        target = np.array([float(v) for v in self.locked])  # type: ignore[arg-type]
        x = np.array(self.x, dtype=float)
        for _ in range(8):  # Gauss-Newton on the locked lengths
            q = self._q_of(x)
            r = q - target
            if float(np.max(np.abs(r))) < 1e-9:
                break
            jac = np.empty((len(q), len(x)))
            for k in range(len(x)):
                dx = np.zeros(len(x))
                dx[k] = 1e-7
                jac[:, k] = (self._q_of(x + dx) - q) / 1e-7
            step, *_ = np.linalg.lstsq(jac, -r, rcond=None)
            x = x + step
        self.x = tuple(float(v) for v in x)
        self.xdot = tuple(0.0 for _ in self.x)
        self._a_last = None
        self._q_at = None
        self._frozen = True

    def _q_of(self, x: np.ndarray) -> np.ndarray:
        if self._ik is not None:
            return np.asarray(self._ik(*x), dtype=float)
        return np.asarray(self.robot.actuator_positions(np.asarray(x), self.params), dtype=float)

    def _advance_springs(self, dt_s: float) -> None:
        """Some drums locked: their cables as stiff critically damped springs, RK4."""
        steps = max(1, math.ceil(dt_s / BRAKED_SUBSTEP_S - 1e-9))
        h = dt_s / steps
        k = BRAKED_CABLE_STIFFNESS_N_PER_M
        mass = float(np.max(np.diag(np.atleast_2d(self._mass_matrix()))))
        c = 2.0 * math.sqrt(k * mass / max(1, len(self.locked)))
        locked = self.locked
        u_drv = self._u
        hi = self._hi
        robot, params = self.robot, self.params
        eps = 1e-6

        def acc(x: np.ndarray, v: np.ndarray) -> np.ndarray:
            q = self._q_of(x)
            qd = (self._q_of(x + eps * v) - q) / eps
            u = np.array(u_drv, dtype=float)
            for i, lk in enumerate(locked):
                if lk is not None:
                    u[i] = min(max(k * (q[i] - lk) + c * qd[i], 0.0), hi[i])
            return np.asarray(robot.forward_dynamics(x, v, u, params), dtype=float)

        x = np.array(self.x, dtype=float)
        v = np.array(self.xdot, dtype=float)
        for _ in range(steps):  # classical RK4 on (x, v), as the unbraked general path
            a1 = acc(x, v)
            v1 = v + 0.5 * h * a1
            a2 = acc(x + 0.5 * h * v, v1)
            v2 = v + 0.5 * h * a2
            a3 = acc(x + 0.5 * h * v1, v2)
            v3 = v + h * a3
            a4 = acc(x + h * v2, v3)
            x = x + h / 6.0 * (v + 2.0 * v1 + 2.0 * v2 + v3)
            v = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        self.x = tuple(float(e) for e in x)
        self.xdot = tuple(float(e) for e in v)
        self._a_last = None
        self._q_at = None

    def _mass_matrix(self) -> np.ndarray:
        mm = getattr(self.robot, "mass_matrix", None)
        if mm is None:
            return np.ones(1)
        return np.asarray(mm(np.asarray(self.x), self.params.dyn), dtype=float)

    def _make_accel(self, w_ext: np.ndarray | None = None) -> Callable[..., tuple[float, ...]]:
        fn = getattr(self.robot, "accel_function", None)
        if fn is not None and w_ext is None:
            return fn(self.params)
        robot, params, n = self.robot, self.params, self.n
        kw = {} if w_ext is None else {"w_ext": w_ext}

        def accel(*args: float) -> tuple[float, ...]:
            x = np.array(args[:n])
            v = np.array(args[n:2 * n])
            u = np.array(args[2 * n:])
            return tuple(float(a) for a in robot.forward_dynamics(x, v, u, params, **kw))

        return accel

    def schedule_wrench(self, t_s: float, wrench: Vector) -> None:
        """Apply the external generalised force ``wrench`` (N, N·m on the task
        coordinates) from plant time t_s on: a disturbance for tests of the supervisor.
        Needs a robot whose ``forward_dynamics`` takes ``w_ext`` (described robots)."""
        self._wext_at = (float(t_s), np.asarray(wrench, dtype=float))

    # PlantPort ---------------------------------------------------------------------
    def set_efforts(self, efforts: Vector) -> None:
        """Apply actuator efforts (held until the next call), clipped to the ratings."""
        if len(efforts) != len(self._lo):
            raise ValueError(f"{len(efforts)} efforts for {len(self._lo)} actuators")
        # `not v >= lo` also maps NaN to lo (no tension): a cable cannot push
        self._u = tuple([lo if not v >= lo else hi if v > hi else float(v)
                         for v, lo, hi in zip(efforts, self._lo, self._hi, strict=True)])
        self._a_last = None

    def advance(self, dt_s: float) -> None:
        """Integrate over dt_s with the held efforts (and the brakes, when any is
        commanded closed)."""
        if True in self._brake_cmd:
            self._advance_braked(dt_s)
            return
        self._advance_unbraked(dt_s)

    def _advance_unbraked(self, dt_s: float) -> None:
        pending = self._wext_at
        if pending is not None and self.t >= pending[0] - 1e-12:
            self._accel = self._make_accel(pending[1])
            self._verlet = None  # the external wrench is in the generic accel only
            self._wext_at = None
        if dt_s != self._steps_for[0]:
            self._steps_for = period_substeps(dt_s, self.substep_s)
        _, steps, h = self._steps_for
        u = self._u
        adv = self._adv  # (method rk4) first: the ARAS-Diamond's compiled period
        if adv is not None:
            r = adv(steps, h, *self.x, *self.xdot, *u)
            r0, r1, r2, r3 = r[0], r[1], r[2], r[3]
            if math.isfinite(r0 + r1 + r2 + r3):  # NaN anywhere propagates into the sum
                x_new = (r0, r1)
                self.x, self.xdot = x_new, (r2, r3)
                if len(r) == 6 and math.isfinite(r[4] + r[5]):
                    self._q_at = (x_new, (r[4], r[5]))  # the actuator positions at x_new
                self.t += dt_s
                return
            # left the workspace within the period: the scalar path raises naming the pose
        f = self._accel
        n = self.n
        vf = self._verlet
        if vf is not None and self._a_last is None and self.method == "verlet":
            # the efforts changed (every control period): the acceleration at the start
            # is evaluated anew anyway, so the whole period goes in one call
            x0, x1, v0, v1 = vf(steps, h, *self.x, *self.xdot, *u)
            self.x, self.xdot = (x0, x1), (v0, v1)
            self.t += dt_s
            return
        if self.method == "verlet" and n == 2 and len(u) == 3:
            self._verlet2(steps, h)
            self.t += dt_s
            return
        if n == 2:
            self._advance2(steps, h)
            self.t += dt_s
            return
        x, v = self.x, self.xdot
        for _ in range(steps):
            a1 = f(*x, *v, *u)
            xm = [x[i] + 0.5 * h * v[i] for i in range(n)]
            v1 = [v[i] + 0.5 * h * a1[i] for i in range(n)]
            a2 = f(*xm, *v1, *u)
            xm2 = [x[i] + 0.5 * h * v1[i] for i in range(n)]
            v2 = [v[i] + 0.5 * h * a2[i] for i in range(n)]
            a3 = f(*xm2, *v2, *u)
            xe = [x[i] + h * v2[i] for i in range(n)]
            v3 = [v[i] + h * a3[i] for i in range(n)]
            a4 = f(*xe, *v3, *u)
            x = tuple(x[i] + h / 6.0 * (v[i] + 2.0 * v1[i] + 2.0 * v2[i] + v3[i])
                      for i in range(n))
            v = tuple(v[i] + h / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
                      for i in range(n))
        self.x, self.xdot = x, v
        self.t += dt_s

    def _verlet2(self, steps: int, h: float) -> None:
        """Velocity Verlet for two coordinates and three efforts (acceleration x-only)."""
        f = self._accel
        u1, u2, u3 = self._u
        x0, x1 = self.x
        v0, v1 = self.xdot
        a = self._a_last or f(x0, x1, v0, v1, u1, u2, u3)
        a0, a1 = a
        hh = 0.5 * h
        for _ in range(steps):
            v0 += hh * a0
            v1 += hh * a1
            x0 += h * v0
            x1 += h * v1
            a0, a1 = f(x0, x1, v0, v1, u1, u2, u3)
            v0 += hh * a0
            v1 += hh * a1
        self._a_last = (a0, a1)
        self.x = (x0, x1)
        self.xdot = (v0, v1)

    def _advance2(self, steps: int, h: float) -> None:
        """RK4 unrolled for two task coordinates (same arithmetic as the general loop)."""
        f = self._accel
        m = len(self._u)
        u1, u2, u3 = self._u if m == 3 else (0.0, 0.0, 0.0)
        x0, x1 = self.x
        v0, v1 = self.xdot
        hh = 0.5 * h
        h6 = h / 6.0
        for _ in range(steps):
            if m == 3:
                a0, a1 = f(x0, x1, v0, v1, u1, u2, u3)
                b0, b1 = f(x0 + hh * v0, x1 + hh * v1, v0 + hh * a0, v1 + hh * a1, u1, u2, u3)
                w0, w1 = v0 + hh * a0, v1 + hh * a1
                c0, c1 = f(x0 + hh * w0, x1 + hh * w1, v0 + hh * b0, v1 + hh * b1, u1, u2, u3)
                y0, y1 = v0 + hh * b0, v1 + hh * b1
                z0, z1 = v0 + h * c0, v1 + h * c1
                d0, d1 = f(x0 + h * y0, x1 + h * y1, z0, z1, u1, u2, u3)
            else:
                uu = self._u
                a0, a1 = f(x0, x1, v0, v1, *uu)
                b0, b1 = f(x0 + hh * v0, x1 + hh * v1, v0 + hh * a0, v1 + hh * a1, *uu)
                w0, w1 = v0 + hh * a0, v1 + hh * a1
                c0, c1 = f(x0 + hh * w0, x1 + hh * w1, v0 + hh * b0, v1 + hh * b1, *uu)
                y0, y1 = v0 + hh * b0, v1 + hh * b1
                z0, z1 = v0 + h * c0, v1 + h * c1
                d0, d1 = f(x0 + h * y0, x1 + h * y1, z0, z1, *uu)
            x0 += h6 * (v0 + 2.0 * w0 + 2.0 * y0 + z0)
            x1 += h6 * (v1 + 2.0 * w1 + 2.0 * y1 + z1)
            v0 += h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
            v1 += h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        self.x = (x0, x1)
        self.xdot = (v0, v1)

    def actuator_positions(self) -> np.ndarray:
        """True actuator positions (cable lengths m, or joint angles rad)."""
        return np.asarray(self.actuator_tuple())

    def actuator_tuple(self) -> tuple[float, ...]:
        """:meth:`actuator_positions` as a tuple of floats (scalar fast path when offered)."""
        at = self._q_at
        if at is not None and at[0] is self.x:  # computed with the period (the same values)
            return at[1]
        if self._ik is not None:
            return self._ik(*self.x)
        return tuple(float(v) for v in self.robot.actuator_positions(np.asarray(self.x),
                                                                      self.params))

    @property
    def efforts(self) -> tuple[float, ...]:
        """The efforts acting now (after clipping)."""
        return self._u
