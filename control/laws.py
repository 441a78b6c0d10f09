"""Controllers as blocks: ``update(t, dt, meas, ref, state) -> (Command, state)``.

* :class:`Theorem1` — the paper's adaptive position-feedback law: observer (8),
  control (10)/(12), adaptation (14) as derived from the Lyapunov function (57)
  (NOTES §1 — the print's (14) has sign errors):

      s = ν + ρ tanh(X̃)
      dθ̂_m/dt = −Γ Y_m(Ẍ_d, Ẋ_d, X)ᵀ s
      dθ̂_k,i/dt = +γ_i sᵀ Y_k,i u

  with θ̃ = θ̂ − θ, each estimate projected into its box after every step.
* :class:`Remark1` — Slotine–Li with measured velocity (16)–(17).
* :class:`Nominal` — the non-adaptive law (7) with the initial estimates held fixed.
* :class:`PD` — PD with gravity compensation on the observer's ν (position only).

Every law ends with Remark 4's distribution (cable robots, m = n + 1) and a final
saturation to the drive limits, counted in ``Command.saturated``.

The reference (X_d, Ẋ_d, Ẍ_d) is passed in by the loop rather than evaluated inside
the law, so the loop can tabulate it once; the state is an explicit immutable value.

Two implementations of the Theorem-1 step exist: :class:`Theorem1` (any n, m with
m − n ∈ {0, 1}; numpy pseudo-inverse and SVD null space) and :class:`Theorem1Fast`
(closed-form right inverse and cross-product null space for n = 2, m = 3 in scalar
Python, for the 1 kHz path). Tests hold them equal to 1e-9.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from control.flat23 import gram, jt_hat
from control.observer import observer_coefficients, observer_initial_state
from control.robots.base import RobotModel
from control.tension import distribute, saturate
from control.types import Command, Measurement, Reference, Vector

LAWS = ("theorem1", "remark1", "nominal", "pd")


@dataclass(frozen=True)
class Gains:
    """Gains of every law (diagonal matrices given by their diagonals).

    Attributes:
        K1: Theorem 1 / nominal: gain on ν (n). Remark 1: K on S. PD: derivative gain.
        K2: Theorem 1 / nominal: gain on X̃ (n). Remark 1: Π. PD: proportional gain.
        delta: observer gain δ = 1/ε, 1/s.
        rho: ρ of (14) and (57), > 0.
        Gamma: dynamic adaptation gains Γ (c).
        gamma_k: kinematic adaptation gains γ_i (ℓ).
    """

    K1: tuple[float, ...]
    K2: tuple[float, ...]
    delta: float
    rho: float
    Gamma: tuple[float, ...]
    gamma_k: tuple[float, ...]

    def check(self, robot: RobotModel) -> None:
        """Raise ValueError naming a gain whose size or sign is wrong."""
        sizes = {"K1": robot.n, "K2": robot.n, "Gamma": len(robot.dyn_names),
                 "gamma_k": len(robot.kin_names)}
        for key, size in sizes.items():
            val = getattr(self, key)
            if len(val) != size:
                raise ValueError(f"gains.{key} has {len(val)} entries; {robot.name} needs {size}")
            if not all(math.isfinite(v) and v >= 0.0 for v in val):
                raise ValueError(f"gains.{key}={list(val)} must be finite and >= 0")
        if not (math.isfinite(self.delta) and self.delta > 0):
            raise ValueError(f"gains.delta={self.delta!r} must be finite and > 0 (1/s)")
        if not (math.isfinite(self.rho) and self.rho >= 0):
            raise ValueError(f"gains.rho={self.rho!r} must be finite and >= 0")


@dataclass(frozen=True)
class EffortConfig:
    """Tension distribution and saturation settings.

    Attributes:
        u_min, u_max: bounds of Remark 4's distribution, N (cable robots only).
        mu1, mu2: weights of (29): near u_min for μ1 ≫ μ2.
        limit_lo, limit_hi: final saturation per actuator (drive limits), N or N·m.
    """

    u_min: float
    u_max: float
    mu1: float
    mu2: float
    limit_lo: tuple[float, ...]
    limit_hi: tuple[float, ...]


class LawState(NamedTuple):
    """Explicit controller state: observer q_c, θ̂_k, θ̂_m, and the counters (immutable)."""

    qc: tuple[float, ...]
    theta_k: tuple[float, ...]
    theta_m: tuple[float, ...]
    saturations: int = 0
    infeasible: int = 0


@dataclass
class Law:
    """Common parts: the robot, gains, effort handling and projection boxes.

    Args:
        robot: the model (its ``jt_terms``/``dyn_regressor`` are used, never its truth).
        gains: see :class:`Gains`.
        effort: see :class:`EffortConfig`.
        theta_k0, theta_m0: initial estimates.
        box_k, box_m: (lo, hi) projection boxes for the estimates.
    """

    robot: RobotModel
    gains: Gains
    effort: EffortConfig
    theta_k0: tuple[float, ...]
    theta_m0: tuple[float, ...]
    box_k: tuple[tuple[float, ...], tuple[float, ...]]
    box_m: tuple[tuple[float, ...], tuple[float, ...]]
    adaptive: bool = True
    _coef: tuple[float, float] = field(default=(0.0, 0.0), init=False, repr=False)

    name = "law"
    uses_velocity = False

    def __post_init__(self) -> None:
        self.gains.check(self.robot)
        self.theta_k0 = tuple(float(v) for v in self.theta_k0)
        self.theta_m0 = tuple(float(v) for v in self.theta_m0)
        self.box_k = (tuple(map(float, self.box_k[0])), tuple(map(float, self.box_k[1])))
        self.box_m = (tuple(map(float, self.box_m[0])), tuple(map(float, self.box_m[1])))
        r = self.robot
        if r.m - r.n not in (0, 1) and not hasattr(r, "distribute_effort"):
            raise ValueError(f"{r.name}: m - n = {r.m - r.n}; Remark 4 handles m - n in (0, 1)")

    def init_state(self, t: float, dt: float, meas: Measurement, ref: Reference) -> LawState:
        """The state before the first tick (ν(0) = 0)."""
        self._coef = observer_coefficients(self.gains.delta, dt)
        err = tuple(float(a - b) for a, b in zip(meas.x, ref.x, strict=True))
        return LawState(observer_initial_state(self.gains.delta, err), tuple(self.theta_k0),
                        tuple(self.theta_m0))

    # shared numpy pieces ---------------------------------------------------------
    def _effort(self, jt_hat: np.ndarray, w: np.ndarray) -> tuple[list[float], int, bool]:
        """u = 𝒥̂ w + J̄̂ ℵ (Remark 4), then the final saturation."""
        r = self.robot
        cfg = self.effort
        dist = getattr(r, "distribute_effort", None)  # a robot's own distribution (m − n ≥ 1)
        if dist is not None:
            u, feasible = dist(jt_hat, w, cfg.u_min, cfg.u_max, cfg.mu1, cfg.mu2)
        elif r.m == r.n:
            u0 = np.linalg.solve(jt_hat, w)
            u, feasible = list(u0), True
        else:
            pinv = np.linalg.pinv(jt_hat)
            u0 = pinv @ w
            null = np.linalg.svd(jt_hat)[2][-1]
            u, _, feasible = distribute(list(u0), list(null), cfg.u_min, cfg.u_max,
                                        cfg.mu1, cfg.mu2)
        u, nsat = saturate(u, cfg.limit_lo, cfg.limit_hi)
        return u, nsat, feasible

    def _adapt(self, state: LawState, dt: float, s: np.ndarray, ym: np.ndarray,
               yk: np.ndarray, u: np.ndarray, sign_m: float) -> tuple[tuple[float, ...], ...]:
        g = self.gains
        th_m = np.asarray(state.theta_m) + sign_m * dt * np.asarray(g.Gamma) * (ym.T @ s)
        th_k = np.asarray(state.theta_k) + dt * np.asarray(g.gamma_k) * np.einsum(
            "i,kij,j->k", s, yk, u)
        th_m = np.clip(th_m, self.box_m[0], self.box_m[1])
        th_k = np.clip(th_k, self.box_k[0], self.box_k[1])
        return tuple(float(v) for v in th_k), tuple(float(v) for v in th_m)

    def update(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: LawState) -> tuple[Command, LawState]:
        raise NotImplementedError


class Theorem1(Law):
    """Theorem 1, generic numpy implementation (any robot; the benchmark baseline)."""

    name = "theorem1"

    def update(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: LawState) -> tuple[Command, LawState]:
        g = self.gains
        x = np.asarray(meas.x, dtype=float)
        e = x - ref.x
        qc = np.asarray(state.qc)
        nu = qc + g.delta * e
        a, b = self._coef
        y0, yk = self.robot.jt_terms(x, np.asarray(meas.q, dtype=float))
        jt_hat = y0 + np.tensordot(np.asarray(state.theta_k), yk, axes=1)
        ym = self._feedforward_regressor(x, ref)
        w = ym @ np.asarray(state.theta_m) - np.asarray(g.K1) * nu - np.asarray(g.K2) * e
        u, nsat, feasible = self._effort(jt_hat, w)
        if self.adaptive:
            s = nu + g.rho * np.tanh(e)
            th_k, th_m = self._adapt(state, dt, s, ym, yk, np.asarray(u), -1.0)
        else:
            th_k, th_m = state.theta_k, state.theta_m
        new = LawState(tuple(float(v) for v in a * qc + b * e), th_k, th_m,
                       state.saturations + (nsat > 0), state.infeasible + (not feasible))
        return Command(np.asarray(u), nu, nsat, feasible), new

    def _feedforward_regressor(self, x: np.ndarray, ref: Reference) -> np.ndarray:
        """Y_m(Ẍ_d, Ẋ_d, X) of (11)."""
        xd_ref = np.asarray(ref.xd, dtype=float)
        return self.robot.dyn_regressor(x, xd_ref, np.asarray(ref.xdd, dtype=float), xd_ref)


class Nominal(Theorem1):
    """The non-adaptive law (7): Theorem 1's structure with θ̂ held at the initial estimates."""

    name = "nominal"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.adaptive = False


class PD(Theorem1):
    """PD with gravity compensation: w = Ĝ(X) − K2 X̃ − K1 ν (ν from the observer);
    Theorem 1's structure with the gravity term alone as feedforward and no adaptation."""

    name = "pd"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.adaptive = False

    def _feedforward_regressor(self, x: np.ndarray, ref: Reference) -> np.ndarray:
        zero = np.zeros(self.robot.n)
        return self.robot.dyn_regressor(x, zero, zero, zero)


class Remark1(Law):
    """Remark 1: Slotine–Li adaptive law with measured velocity (16)–(17).

    v = Ẋ_d − Π X̃, S = Ẋ − v, u = 𝒥̂(Y_m(v̇, v, Ẋ, X) θ̂_m − K S) + J̄̂ ℵ,
    dθ̂_m/dt = −Γ Y_mᵀ S, dθ̂_k,i/dt = γ_i Sᵀ Y_k,i u. Gains: K = K1, Π = K2.
    """

    name = "remark1"
    uses_velocity = True

    def update(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: LawState) -> tuple[Command, LawState]:
        if meas.xdot is None:
            raise ValueError("remark1 needs a measured velocity (Measurement.xdot)")
        g = self.gains
        x = np.asarray(meas.x, dtype=float)
        xdot = np.asarray(meas.xdot, dtype=float)
        e = x - ref.x
        pi = np.asarray(g.K2)
        v = ref.xd - pi * e
        vdot = ref.xdd - pi * (xdot - ref.xd)
        s = xdot - v
        y0, yk = self.robot.jt_terms(x, np.asarray(meas.q, dtype=float))
        jt_hat = y0 + np.tensordot(np.asarray(state.theta_k), yk, axes=1)
        ym = self.robot.dyn_regressor(x, xdot, vdot, v)
        w = ym @ np.asarray(state.theta_m) - np.asarray(g.K1) * s
        u, nsat, feasible = self._effort(jt_hat, w)
        th_k, th_m = self._adapt(state, dt, s, ym, yk, np.asarray(u), -1.0)
        new = LawState(state.qc, th_k, th_m, state.saturations + (nsat > 0),
                       state.infeasible + (not feasible))
        return Command(np.asarray(u), s, nsat, feasible), new


class Theorem1Fast(Law):
    """Theorem 1 for n = 2, m = 3 in scalar Python (the 1 kHz path).

    Requires the robot to provide ``fast_kernels()`` returning
    ``(jt_flat, ym_flat)``: ``jt_flat(x, y, q1, q2, q3) -> (Y0, (Yk_1, …))`` with each
    matrix a row-major 6-tuple, and ``ym_flat(x, y, xd0, xd1, xdd0, xdd1) -> (row0, row1)``
    giving Y_m(Ẍ_d, Ẋ_d, X). The right inverse is Aᵀ(AAᵀ)⁻¹ in closed form and the
    null vector is the cross product of the two rows of A = Ĵᵀ.
    """

    name = "theorem1"

    def __post_init__(self) -> None:
        super().__post_init__()
        r = self.robot
        if (r.n, r.m) != (2, 3) or not hasattr(r, "fast_kernels"):
            raise ValueError(f"Theorem1Fast needs n=2, m=3 and fast_kernels(); {r.name} has "
                             f"n={r.n}, m={r.m}")
        self._jt, self._ym = r.fast_kernels()
        g = self.gains
        self._k = (g.K1[0], g.K1[1], g.K2[0], g.K2[1], g.delta, g.rho)
        c = self.effort
        self._eff = (c.u_min, c.u_max, c.mu1, c.mu2, c.limit_lo, c.limit_hi)
        self._adapt_consts = (g.gamma_k, g.Gamma, self.box_k[0], self.box_k[1], self.box_m[0],
                              self.box_m[1])

    def update(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: LawState) -> tuple[Command, LawState]:
        k10, k11, k20, k21, delta, rho = self._k
        x0 = float(meas.x[0])
        x1 = float(meas.x[1])
        rx, rxd, rxdd = ref.x, ref.xd, ref.xdd
        e0 = x0 - rx[0]
        e1 = x1 - rx[1]
        qc0, qc1 = state.qc
        nu0 = qc0 + delta * e0
        nu1 = qc1 + delta * e1
        q = meas.q
        y0, yks = self._jt(x0, x1, float(q[0]), float(q[1]), float(q[2]))
        th_k = state.theta_k
        a = jt_hat(y0, yks, th_k)
        ym0, ym1 = self._ym(x0, x1, rxd[0], rxd[1], rxdd[0], rxdd[1])
        th_m = state.theta_m
        w0 = -k10 * nu0 - k20 * e0
        w1 = -k11 * nu1 - k21 * e1
        for yv0, yv1, th in zip(ym0, ym1, th_m, strict=True):
            w0 += yv0 * th
            w1 += yv1 * th
        a0, a1, a2, a3, a4, a5 = a
        p00, p01, p11 = gram(a)
        det = p00 * p11 - p01 * p01
        z0 = (p11 * w0 - p01 * w1) / det
        z1 = (p00 * w1 - p01 * w0) / det
        u0 = (a0 * z0 + a3 * z1, a1 * z0 + a4 * z1, a2 * z0 + a5 * z1)
        null = (a1 * a5 - a2 * a4, a2 * a3 - a0 * a5, a0 * a4 - a1 * a3)
        u_min, u_max, mu1, mu2, lim_lo, lim_hi = self._eff
        u, _, feasible = distribute(u0, null, u_min, u_max, mu1, mu2)
        u, nsat = saturate(u, lim_lo, lim_hi)
        if self.adaptive:
            s0 = nu0 + rho * math.tanh(e0)
            s1 = nu1 + rho * math.tanh(e1)
            u_0, u_1, u_2 = u
            gk, gm, kl, kh, ml, mh = self._adapt_consts
            new_k = []
            for i, th in enumerate(th_k):
                yk = yks[i]
                v = th + dt * gk[i] * (s0 * (yk[0] * u_0 + yk[1] * u_1 + yk[2] * u_2)
                                       + s1 * (yk[3] * u_0 + yk[4] * u_1 + yk[5] * u_2))
                lo = kl[i]
                hi = kh[i]
                new_k.append(lo if v < lo else hi if v > hi else v)
            new_m = []
            for j, th in enumerate(th_m):
                v = th - dt * gm[j] * (ym0[j] * s0 + ym1[j] * s1)
                lo = ml[j]
                hi = mh[j]
                new_m.append(lo if v < lo else hi if v > hi else v)
            th_k_new: tuple[float, ...] = tuple(new_k)
            th_m_new: tuple[float, ...] = tuple(new_m)
        else:
            th_k_new, th_m_new = th_k, th_m
        ca, cb = self._coef
        new = LawState((ca * qc0 + cb * e0, ca * qc1 + cb * e1), th_k_new, th_m_new,
                       state.saturations + (nsat > 0), state.infeasible + (not feasible))
        return Command(u, (nu0, nu1), nsat, feasible), new  # type: ignore[arg-type]


def make_law(name: str, robot: RobotModel, gains: Gains, effort: EffortConfig,
             theta_k0: Vector, theta_m0: Vector, box_k: tuple[Vector, Vector],
             box_m: tuple[Vector, Vector], fast: bool = True) -> Law:
    """Build the law ``name`` (one of :data:`LAWS`).

    ``fast`` selects :class:`Theorem1Fast` for theorem1 where the robot allows it.

    Raises:
        ValueError: unknown name (lists the allowed ones) or gains of the wrong shape.
    """
    bk = (tuple(map(float, box_k[0])), tuple(map(float, box_k[1])))
    bm = (tuple(map(float, box_m[0])), tuple(map(float, box_m[1])))
    args = (robot, gains, effort, tuple(map(float, theta_k0)), tuple(map(float, theta_m0)),
            bk, bm)
    if name == "theorem1":
        own = getattr(robot, "fast_theorem1", None) if fast else None
        if own is not None:  # a robot's own arrangement of the same law (described robots)
            return own(*args)
        if fast and (robot.n, robot.m) == (2, 3) and hasattr(robot, "fast_kernels"):
            return Theorem1Fast(*args)
        return Theorem1(*args)
    if name == "nominal":
        return Nominal(*args)
    if name == "remark1":
        return Remark1(*args)
    if name == "pd":
        return PD(*args)
    raise ValueError(f"controller={name!r} unknown; allowed: {', '.join(LAWS)}")
