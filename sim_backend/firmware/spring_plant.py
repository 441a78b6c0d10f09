"""A minimal stand-in plant for the simulated firmware (tests and the pty process).

Each actuator is an independent cable on a spring-loaded drum: length q (m) obeys
``m q'' = k (q_rest − q) − c q' − u`` with u the cable tension clipped to [0, 80] N, so
more tension winds the cable in. It implements :class:`sim_backend.firmware.core.PlantPort`
and models nothing of the robot: the real plant is ``sim_backend.plant.Plant``.
Integration is exact enough for tests: semi-implicit Euler in 0.1 ms sub-steps.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

TENSION_MAX_N = 80.0


class SpringCablePlant:
    """Independent spring-loaded cables (see module docstring).

    Args:
        q0_m: initial (and rest) length per actuator, m.
        mass_kg, stiffness_n_per_m, damping_n_s_per_m: per-actuator constants.
    """

    def __init__(
        self,
        q0_m: Sequence[float] = (1.0, 1.2, 0.8),
        *,
        mass_kg: float = 0.5,
        stiffness_n_per_m: float = 400.0,
        damping_n_s_per_m: float = 20.0,
    ) -> None:
        self.q = np.array(q0_m, dtype=float)
        self.qd = np.zeros_like(self.q)
        self.q_rest = self.q.copy()
        self.m, self.k, self.c = mass_kg, stiffness_n_per_m, damping_n_s_per_m
        self.u = np.zeros_like(self.q)
        self.t_s = 0.0
        #: every effort vector received, for tests checking limits over a run
        self.max_effort_seen = 0.0

    def set_efforts(self, efforts: Sequence[float]) -> None:
        """Cable tensions, N, clipped to [0, 80]."""
        u = np.asarray(efforts, dtype=float)
        if u.shape != self.q.shape:
            raise ValueError(f"{u.shape} efforts, expected {self.q.shape}")
        self.max_effort_seen = max(self.max_effort_seen, float(np.max(u)) if u.size else 0.0)
        self.u = np.clip(np.nan_to_num(u, nan=0.0), 0.0, TENSION_MAX_N)

    def advance(self, dt_s: float) -> None:
        """Integrate ``dt_s`` seconds."""
        n = max(1, int(np.ceil(dt_s / 1e-4)))
        h = dt_s / n
        for _ in range(n):
            acc = (self.k * (self.q_rest - self.q) - self.c * self.qd - self.u) / self.m
            self.qd += h * acc
            self.q += h * self.qd
        self.t_s += dt_s

    def actuator_positions(self) -> np.ndarray:
        """Cable lengths, m."""
        return self.q.copy()
