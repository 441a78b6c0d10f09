"""Desired trajectories X_d(t): C² with analytic first and second derivatives.

Every trajectory has ``sample(t) -> Reference`` and the vectorised
``sample_many(ts) -> (x, xd, xdd)`` with arrays of shape (len(ts), n).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from control.types import Reference


class Trajectory:
    """Base: subclasses implement :meth:`sample_many`."""

    n: int

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def sample(self, t: float) -> Reference:
        x, xd, xdd = self.sample_many(np.array([t], dtype=float))
        return Reference(x[0], xd[0], xdd[0])

    def speed_bound(self, horizon_s: float, step_s: float = 1e-3) -> float:
        """max ‖Ẋ_d‖ over [0, horizon] (κ_Ẋd of the stability conditions)."""
        ts = np.arange(0.0, horizon_s + step_s, step_s)
        _, xd, _ = self.sample_many(ts)
        return float(np.max(np.linalg.norm(xd, axis=1)))


@dataclass(frozen=True)
class Sinusoids(Trajectory):
    """Per axis X_d,i(t) = offset_i + amplitude_i · sin(ω_i t + phase_i).

    The paper's figure-eight (40) is offset (1, 0.82) m, amplitude (0.2, 0.1) m,
    ω (2π/5, 4π/5) rad/s, phase (−π/2, 0); the ARAS-Diamond trajectory (48) is
    offset (π/2, π/3), amplitude (π/9, π/9), ω (1, 1), phase (0, 0).
    """

    offset: tuple[float, ...]
    amplitude: tuple[float, ...]
    omega: tuple[float, ...]
    phase: tuple[float, ...]

    def __post_init__(self) -> None:
        lens = {len(self.offset), len(self.amplitude), len(self.omega), len(self.phase)}
        if len(lens) != 1:
            raise ValueError("offset, amplitude, omega and phase must have the same length")
        for name in ("offset", "amplitude", "omega", "phase"):
            if not all(math.isfinite(v) for v in getattr(self, name)):
                raise ValueError(f"trajectory {name}={getattr(self, name)!r} must be finite")

    @property
    def n(self) -> int:  # type: ignore[override]
        return len(self.offset)

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(ts, dtype=float)[:, None]
        off = np.asarray(self.offset)
        amp = np.asarray(self.amplitude)
        w = np.asarray(self.omega)
        arg = w * t + np.asarray(self.phase)
        s = np.sin(arg)
        c = np.cos(arg)
        return off + amp * s, amp * w * c, -amp * w * w * s


def figure_eight() -> Sinusoids:
    """The paper's trajectory (40): x = 1 − 0.2 cos(2πt/5), y = 0.82 + 0.1 sin(4πt/5)."""
    return Sinusoids((1.0, 0.82), (0.2, 0.1), (2 * math.pi / 5, 4 * math.pi / 5),
                     (-math.pi / 2, 0.0))


def circle(center: Sequence[float] = (1.0, 0.82), radius: float = 0.15,
           period_s: float = 5.0) -> Sinusoids:
    """A circle in the plane traversed counter-clockwise, starting at angle 0."""
    if not (radius > 0 and period_s > 0):
        raise ValueError(f"circle radius={radius!r} m and period_s={period_s!r} s must be > 0")
    w = 2 * math.pi / period_s
    return Sinusoids(tuple(center), (radius, radius), (w, w), (math.pi / 2, 0.0))


@dataclass(frozen=True)
class MinimumJerk(Trajectory):
    """Minimum-jerk point-to-point motion from ``start`` to ``goal`` in ``duration_s``,
    starting at ``t0_s``; constant before and after (zero velocity and acceleration
    at both ends, so C² everywhere): s(τ) = 10τ³ − 15τ⁴ + 6τ⁵.
    """

    start: tuple[float, ...]
    goal: tuple[float, ...]
    duration_s: float
    t0_s: float = 0.0

    def __post_init__(self) -> None:
        if len(self.start) != len(self.goal):
            raise ValueError("start and goal must have the same length")
        if not (self.duration_s > 0):
            raise ValueError(f"duration_s={self.duration_s!r} must be > 0 s")

    @property
    def n(self) -> int:  # type: ignore[override]
        return len(self.start)

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = self.duration_s
        tau = np.clip((np.asarray(ts, dtype=float) - self.t0_s) / T, 0.0, 1.0)[:, None]
        inside = ((tau > 0.0) & (tau < 1.0)).astype(float)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        sd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T * inside
        sdd = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2 * inside
        a = np.asarray(self.start)
        delta = np.asarray(self.goal) - a
        return a + delta * s, delta * sd, delta * sdd


#: trajectory kinds a scenario may name
KINDS = ("figure_eight", "circle", "min_jerk", "sinusoids")
#: the ``trajectory`` keys each kind accepts besides ``kind``, and those it requires
PARAMS: dict[str, tuple[str, ...]] = {
    "figure_eight": (), "circle": ("center", "radius", "period_s"),
    "min_jerk": ("start", "goal", "duration_s", "t0_s"),
    "sinusoids": ("offset", "amplitude", "omega", "phase")}
REQUIRED: dict[str, tuple[str, ...]] = {
    "min_jerk": ("start", "goal", "duration_s"),
    "sinusoids": ("offset", "amplitude", "omega", "phase")}
#: what each parameter is (SI units; one entry per task axis where a list)
PARAM_MEANINGS = {
    "center": "circle centre, m", "radius": "circle radius, m (> 0)",
    "period_s": "circle period, s (> 0)", "start": "start pose, task units",
    "goal": "goal pose, task units", "duration_s": "motion time, s (> 0)",
    "t0_s": "start time of the motion, s (default 0)", "offset": "offset per axis",
    "amplitude": "amplitude per axis", "omega": "angular frequency per axis, rad/s",
    "phase": "phase per axis, rad"}


def make_trajectory(kind: str, **params: object) -> Trajectory:
    """Build a trajectory from a scenario's ``trajectory`` section.

    Raises:
        ValueError: unknown kind (lists the allowed ones) or bad parameters.
    """
    required = REQUIRED.get(kind, ())
    missing = [k for k in required if k not in params]
    if missing:
        raise ValueError(f"trajectory kind={kind!r} needs trajectory.{', trajectory.'.join(missing)} "
                         f"(all of: {', '.join(required)})")
    allowed = PARAMS.get(kind)
    if allowed is not None and set(params) - set(allowed):
        raise ValueError(f"trajectory kind={kind!r}: unknown key(s) "
                         f"{sorted(set(params) - set(allowed))}; allowed: {list(allowed) or 'none'}")
    if kind == "figure_eight":
        return figure_eight()
    if kind == "circle":
        return circle(**params)  # type: ignore[arg-type]
    if kind == "min_jerk":
        return MinimumJerk(tuple(params["start"]), tuple(params["goal"]),  # type: ignore[arg-type]
                           float(params["duration_s"]), float(params.get("t0_s", 0.0)))  # type: ignore[arg-type]
    if kind == "sinusoids":
        return Sinusoids(*(tuple(params[k]) for k in ("offset", "amplitude", "omega", "phase")))  # type: ignore[arg-type]
    raise ValueError(f"trajectory kind={kind!r} unknown; allowed: {', '.join(KINDS)}")
