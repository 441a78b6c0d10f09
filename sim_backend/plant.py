"""The simulated plant: the robot's dynamics (1) with its true parameters.

Integrated by classical RK4 at ``substeps`` fixed steps per control period, with the
actuator effort held (zero-order hold) over the period. Cable tensions can only
pull: they are clipped to [0, rating] at the drum before they act.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from control.robots.base import ParameterSet, RobotModel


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

    def __init__(self, robot: RobotModel, params: ParameterSet, x0: Sequence[float],
                 xdot0: Sequence[float] | None = None, substep_s: float = 5e-4) -> None:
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

    def _make_accel(self) -> Callable[..., tuple[float, ...]]:
        fn = getattr(self.robot, "accel_function", None)
        if fn is not None:
            return fn(self.params)
        robot, params, n = self.robot, self.params, self.n

        def accel(*args: float) -> tuple[float, ...]:
            x = np.array(args[:n])
            v = np.array(args[n:2 * n])
            u = np.array(args[2 * n:])
            return tuple(float(a) for a in robot.forward_dynamics(x, v, u, params))

        return accel

    # PlantPort ---------------------------------------------------------------------
    def set_efforts(self, efforts: Sequence[float]) -> None:
        """Apply actuator efforts (held until the next call), clipped to the ratings."""
        u = []
        for val, lo, hi in zip(efforts, self._lo, self._hi, strict=True):
            val = float(val)
            u.append(lo if not (val >= lo) else hi if val > hi else val)
        self._u = tuple(u)

    def advance(self, dt_s: float) -> None:
        """Integrate over dt_s with the held efforts."""
        steps = max(1, int(np.ceil(dt_s / self.substep_s - 1e-9)))
        h = dt_s / steps
        f = self._accel
        u = self._u
        n = self.n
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

    def actuator_positions(self) -> np.ndarray:
        """True actuator positions (cable lengths m, or joint angles rad)."""
        return self.robot.actuator_positions(np.asarray(self.x), self.params)

    @property
    def efforts(self) -> tuple[float, ...]:
        """The efforts acting now (after clipping)."""
        return self._u
