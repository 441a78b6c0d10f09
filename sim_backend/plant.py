"""The simulated plant: the robot's dynamics (1) with its true parameters.

Integrated at a fixed step ``substep_s`` finer than the control period, with the
actuator effort held (zero-order hold) over the period: by velocity Verlet (one
acceleration evaluation a step, symplectic, second order) for robots whose
acceleration does not depend on the velocity (``robot.accel_uses_velocity`` False:
Kamal-ol-molk, C = 0 and F_v = 0), by classical RK4 otherwise. Cable tensions can only
pull: they are clipped to [0, rating] at the drum before they act.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from control.robots.base import ParameterSet, RobotModel
from control.types import Vector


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
        """Integrate over dt_s with the held efforts."""
        pending = self._wext_at
        if pending is not None and self.t >= pending[0] - 1e-12:
            self._accel = self._make_accel(pending[1])
            self._verlet = None  # the external wrench is in the generic accel only
            self._wext_at = None
        if dt_s == self._steps_for[0]:
            _, steps, h = self._steps_for
        else:
            steps = max(1, math.ceil(dt_s / self.substep_s - 1e-9))
            h = dt_s / steps
            self._steps_for = (dt_s, steps, h)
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
