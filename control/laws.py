"""Controllers as blocks: ``update(t, dt, meas, ref, state) -> (Command, state)``.

* :class:`Theorem1` — the paper's adaptive position-feedback law: observer (8),
  control (10)/(12), adaptation (14) as derived from the Lyapunov function (57)
  (docs/paper/equations.md — the print's (14) has sign errors):

      s = ν + ρ tanh(X̃)
      dθ̂_m/dt = −Γ Y_m(Ẍ_d, Ẋ_d, X)ᵀ s
      dθ̂_k,i/dt = +γ_i sᵀ Y_k,i u

  with θ̃ = θ̂ − θ, each estimate projected into its box after every step.
* :class:`Remark1` — Slotine–Li with measured velocity (16)–(17).
* :class:`Nominal` — the non-adaptive law (7) with the initial estimates held fixed.
* :class:`PD` — PD with gravity compensation on the observer's ν (position only).

Every law ends with Remark 4's distribution (cable robots, m = n + 1) and a final
saturation to the drive limits, counted in ``Command.saturated``.

Where the Lyapunov argument does not hold, :class:`AdaptConfig` decides (the paper is
silent): in a cycle whose command the final saturation clipped or whose distribution was
infeasible, the estimates are held (``on_saturation="freeze"``) or integrated as printed
(``"integrate"``); an optional σ-modification leaks every estimate toward its nominal
value. Every cycle the estimated Jᵀ's condition number is computed and reported in
``Command.condition``; above ``AdaptConfig.max_condition`` (or when Ĵᵀ is singular) the
law computes no inverse, commands the lowest-magnitude admissible effort and does not
adapt — the supervisor turns the reported value into a safe stop. That decision is
:func:`control.guard.condition_guard`, called by every implementation (both here, the
described robots' step and the compiled kernels); none raises.

The reference (X_d, Ẋ_d, Ẍ_d) is passed in by the loop rather than evaluated inside
the law, so the loop can tabulate it once; the state is an explicit immutable value.

Two implementations of the Theorem-1 step exist: :class:`Theorem1` (any n, m with
m − n ∈ {0, 1}; numpy pseudo-inverse and SVD null space) and :class:`Theorem1Fast`
(closed-form right inverse and cross-product null space for n = 2, m = 3 in scalar
Python, for the 1 kHz path). Tests hold them equal to 1e-9.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from control.flat23 import jt_hat
from control.friction import FrictionTerms, aux_size, ls_on
from control.friction import actuator_compensation as _fr_comp
from control.friction import adapt as _fr_adapt
from control.friction import clip_eigenvalues2 as _clip_eigenvalues2
from control.friction import gradient_signal as _fr_grad
from control.friction import initial_aux as _fr_aux0
from control.friction import ls_gain as _fr_ls
from control.friction import static_regressor as _fr_static
from control.guard import SINGULAR_CONDITION as SINGULAR_CONDITION  # re-exported
from control.guard import adaptation_hold, condition_guard
from control.observer import observer_coefficients, observer_initial_state
from control.robots.base import RobotModel
from control.tension import distribute, distribute3, saturate
from control.types import Command, Measurement, Reference, Vector

#: laws that are another law with its friction terms on (control.friction) -> that law
FRICTION_LAWS = {"theorem1_friction": "theorem1", "remark1_friction": "remark1",
                 "nominal_friction": "nominal"}
LAWS = ("theorem1", "remark1", "nominal", "pd", *FRICTION_LAWS)
#: what the adaptation does in a cycle whose command was clipped or infeasible
ON_SATURATION = ("freeze", "integrate")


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


@dataclass(frozen=True)
class AdaptConfig:
    """How adaptation behaves where the paper's argument does not cover it (docs/paper/gains.md).

    Attributes:
        on_saturation: ``"freeze"`` holds every estimate in a cycle where the final
            saturation clipped or the distribution reported infeasible (the applied
            tension is then not the one the Lyapunov derivative assumes), and for
            ``hold_after_clip_s`` after it; ``"integrate"`` adapts as printed (the paper).
        hold_after_clip_s: with ``freeze``, how long the estimates stay held after the
            last clipped or infeasible cycle, s: the tracking error a clipped stretch
            leaves behind (and the unclipped cycles inside an intermittently clipped
            stretch) is not a parameter error, so it is not integrated into one.
        leakage_per_s: σ of the σ-modification dθ̂/dt = (law) − σ (θ̂ − θ_nom), 1/s;
            0 switches it off. It bounds the estimates near θ_nom at the price of a bias.
        max_condition: largest condition number of the estimated Jᵀ the law inverts;
            above it (or when Ĵᵀ is singular) the law returns the lowest-magnitude
            admissible effort, does not adapt, and reports the value in
            ``Command.condition`` for the supervisor's safe stop.
        identify: optional ``identify(x, q) -> θ_k`` called by :meth:`Law.init_state` on
            the first measurement (start-up identification at the homing pose); a
            result outside the projection box refuses the run (it is not clamped).
    """

    on_saturation: str = "freeze"
    hold_after_clip_s: float = 0.0
    leakage_per_s: float = 0.0
    max_condition: float = math.inf
    identify: Callable[[Vector, Vector], Vector] | None = None

    def __post_init__(self) -> None:
        if self.on_saturation not in ON_SATURATION:
            raise ValueError(f"adaptation.on_saturation={self.on_saturation!r} unknown; "
                             f"allowed: {', '.join(ON_SATURATION)}")
        if not (math.isfinite(self.hold_after_clip_s) and self.hold_after_clip_s >= 0.0):
            raise ValueError(f"adaptation.hold_after_clip_s={self.hold_after_clip_s!r} must be "
                             "finite and >= 0 (s)")
        if not (math.isfinite(self.leakage_per_s) and self.leakage_per_s >= 0.0):
            raise ValueError(f"adaptation.leakage_per_s={self.leakage_per_s!r} must be finite "
                             "and >= 0 (1/s)")
        if not self.max_condition > 1.0:
            raise ValueError(f"max_condition={self.max_condition!r} must be > 1")


def condition_from_gram(p00: float, p01: float, p11: float) -> float:
    """cond(A) = σ_max/σ_min of a 2 × m matrix A from the entries of A Aᵀ: λ_max/√det
    (σ² are the eigenvalues λ of A Aᵀ, and λ_min = det/λ_max); inf if singular or above
    :data:`SINGULAR_CONDITION`. :class:`Theorem1Fast` inlines the same expression."""
    det = p00 * p11 - p01 * p01
    if not det > 0.0:
        return math.inf
    dd = p00 - p11
    cond = 0.5 * (p00 + p11 + math.sqrt(dd * dd + 4.0 * p01 * p01)) / math.sqrt(det)
    return condition_guard(cond, math.inf)[0]


class LawState(NamedTuple):
    """Explicit controller state: observer q_c, θ̂_k, θ̂_m, the counters and the end of an
    adaptation hold after a clipped cycle (immutable)."""

    qc: tuple[float, ...]
    theta_k: tuple[float, ...]
    theta_m: tuple[float, ...]
    saturations: int = 0
    infeasible: int = 0
    #: the estimates are held until this time, s (``AdaptConfig.hold_after_clip_s``)
    hold_until_s: float = -math.inf
    #: the friction estimates θ̂_f (:class:`control.friction.FrictionTerms`; empty: none)
    theta_f: tuple[float, ...] = ()
    #: the friction adaptation's own state (control.friction.gradient_signal; empty: none)
    fr_aux: tuple[float, ...] = ()


@dataclass
class Law:
    """Common parts: the robot, gains, effort handling and projection boxes.

    Args:
        robot: the model (its ``jt_terms``/``dyn_regressor`` are used, never its truth).
        gains: see :class:`Gains`.
        effort: see :class:`EffortConfig`.
        theta_k0, theta_m0: initial estimates.
        box_k, box_m: (lo, hi) projection boxes for the estimates.
        adapt: see :class:`AdaptConfig`.
        theta_k_nom, theta_m_nom: nominal values the σ-modification leaks toward
            (default: the centres of the boxes).
        friction: the drive-train friction, reflected inertia and static-friction terms
            (:mod:`control.friction`); None or all off: the law without them.
    """

    robot: RobotModel
    gains: Gains
    effort: EffortConfig
    theta_k0: tuple[float, ...]
    theta_m0: tuple[float, ...]
    box_k: tuple[tuple[float, ...], tuple[float, ...]]
    box_m: tuple[tuple[float, ...], tuple[float, ...]]
    adaptive: bool = True
    adapt: AdaptConfig = field(default_factory=AdaptConfig)
    theta_k_nom: tuple[float, ...] | None = None
    theta_m_nom: tuple[float, ...] | None = None
    friction: FrictionTerms | None = None
    _coef: tuple[float, float] = field(default=(0.0, 0.0), init=False, repr=False)
    #: the start-up identification's result (None when none ran), for the run's report
    identified_k: tuple[float, ...] | None = field(default=None, init=False, repr=False)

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
        if self.theta_k_nom is None:
            self.theta_k_nom = tuple(0.5 * (a + b) for a, b in zip(*self.box_k, strict=True))
        if self.theta_m_nom is None:
            self.theta_m_nom = tuple(0.5 * (a + b) for a, b in zip(*self.box_m, strict=True))
        self.theta_k_nom = tuple(map(float, self.theta_k_nom))
        self.theta_m_nom = tuple(map(float, self.theta_m_nom))
        fr = self.friction
        if fr is not None and (fr.m, fr.n) != (r.m, r.n):
            raise ValueError(f"friction terms for m={fr.m}, n={fr.n}; {r.name} has m={r.m}, "
                             f"n={r.n}")
        #: the friction terms when any is on, else None (the law without them, unchanged)
        self._fr = fr if fr is not None and fr.active else None
        lo = np.maximum(0.0, np.asarray(self.effort.limit_lo, dtype=float))
        #: the lowest-magnitude admissible effort: what an ill-conditioned cycle commands
        self._safe_u = [float(v) for v in np.minimum(lo, np.asarray(self.effort.limit_hi))]

    def init_state(self, t: float, dt: float, meas: Measurement, ref: Reference) -> LawState:
        """The state before the first tick (ν(0) = 0).

        With ``adapt.identify`` the kinematic estimates start from its result at this
        first measurement instead of ``theta_k0``.

        Raises:
            ValueError: the identification gave a non-finite value or one outside the
                projection box (:meth:`_check_identified`, naming the figures).
        """
        self._coef = observer_coefficients(self.gains.delta, dt)
        err = tuple(float(a - b) for a, b in zip(meas.x, ref.x, strict=True))
        th_k = tuple(self.theta_k0)
        ident = self.adapt.identify
        self.identified_k = None
        if ident is not None and self.adaptive:
            got = [float(v) for v in ident(meas.x, meas.q)]
            self._check_identified(got)
            th_k = tuple(got)
            self.identified_k = th_k
        th_f = tuple(self.friction.theta0) if self.friction is not None else ()
        return LawState(observer_initial_state(self.gains.delta, err), th_k,
                        tuple(self.theta_m0), theta_f=th_f)

    def _check_identified(self, got: list[float]) -> None:
        """Refuse a start-up identification that gives no finite value or lands outside the
        projection box: the robot then differs from its description by more than the box
        allows (or the homing pose, the encoders' home lengths or the camera are wrong),
        and clamping the result into the box would start the run from estimates known to
        be wrong. The message names every parameter outside, its value and its box."""
        names = self.robot.kin_names
        units = getattr(self.robot, "param_units", {})
        if len(got) != len(names):
            raise ValueError(f"start-up identification gave {len(got)} values; "
                             f"{self.robot.name} has {len(names)} kinematic parameters")
        bad = []
        for name, v, a, b in zip(names, got, *self.box_k, strict=True):
            # the box edges with a relative rounding margin (an identification at a box
            # edge computed in another order is not outside it)
            tol = 1e-9 * max(1.0, abs(a), abs(b))
            if not a - tol <= v <= b + tol:
                unit = units.get(name, "")
                bad.append(f"{name} = {v:.6g}{' ' + unit if unit else ''} outside "
                           f"[{a:.6g}, {b:.6g}]")
        if bad:
            raise ValueError(
                "start check: the start-up identification at the homing pose gave "
                + "; ".join(bad) + " (the projection box, nominal ± projection.kinematic): "
                "the robot differs from its description more than the box allows, or the "
                "homing pose, the encoders' home lengths or the camera are wrong; measure "
                "the robot or widen projection.kinematic")

    def _hold(self, t: float, nsat: int, feasible: bool, state: LawState) -> tuple[bool, float]:
        """(hold the estimates this cycle?, the new hold end): with ``freeze``, a clipped or
        infeasible cycle holds them, and so do the ``hold_after_clip_s`` after it."""
        return adaptation_hold(t, nsat > 0 or not feasible, state.hold_until_s,
                               self.adapt.on_saturation == "freeze",
                               self.adapt.hold_after_clip_s)

    # shared numpy pieces ---------------------------------------------------------
    def _effort(self, jt_hat: np.ndarray, w: np.ndarray, offset: np.ndarray | None = None
                ) -> tuple[list[float], int, bool, float]:
        """u = 𝒥̂ w + J̄̂ ℵ (Remark 4) (+ ``offset``, the drive trains' estimated friction
        and inertia, in actuator space), then the final saturation; also cond(Ĵᵀ).

        Above ``adapt.max_condition`` (or singular, or not finite) no inverse is formed:
        the lowest-magnitude admissible effort is returned with feasible = False.
        """
        cfg = self.effort
        if not np.all(np.isfinite(jt_hat)):
            return list(self._safe_u), 0, False, math.inf
        _, sv, vt = np.linalg.svd(jt_hat)
        cond, invert = condition_guard(float(sv[0] / sv[-1]) if sv[-1] > 0.0 else math.inf,
                                       self.adapt.max_condition)
        if not invert:
            return list(self._safe_u), 0, False, cond
        u, feasible = self._distribute(jt_hat, w, vt, cfg.u_min, cfg.u_max)
        if offset is not None:
            u = [float(a + b) for a, b in zip(u, offset, strict=True)]
            if any(not lo <= v <= hi for v, lo, hi in zip(u, cfg.limit_lo, cfg.limit_hi,
                                                         strict=True)):
                # the tension bounds the command u + offset can still meet, when the
                # drive limits would clip it
                u_lo = max(cfg.u_min, max(a - b for a, b in zip(cfg.limit_lo, offset,
                                                                strict=True)))
                u_hi = min(cfg.u_max, min(a - b for a, b in zip(cfg.limit_hi, offset,
                                                                strict=True)))
                if u_lo < u_hi:
                    u, feasible = self._distribute(jt_hat, w, vt, u_lo, u_hi)
                    u = [float(a + b) for a, b in zip(u, offset, strict=True)]
        u, nsat = saturate(u, cfg.limit_lo, cfg.limit_hi)
        return u, nsat, feasible, cond

    def _distribute(self, jt_hat: np.ndarray, w: np.ndarray, vt: np.ndarray, u_lo: float,
                    u_hi: float) -> tuple[list[float], bool]:
        """Remark 4's distribution of w between the bounds [u_lo, u_hi]."""
        r = self.robot
        cfg = self.effort
        dist = getattr(r, "distribute_effort", None)  # a robot's own distribution (m − n ≥ 1)
        if dist is not None:
            u, feasible = dist(jt_hat, w, u_lo, u_hi, cfg.mu1, cfg.mu2)
        elif r.m == r.n:
            u0 = np.linalg.solve(jt_hat, w)
            u, feasible = list(u0), True
        else:
            pinv = np.linalg.pinv(jt_hat)
            u0 = pinv @ w
            null = vt[-1]
            u, _, feasible = distribute(list(u0), list(null), u_lo, u_hi,
                                        cfg.mu1, cfg.mu2)
        return u, feasible

    def _adapt(self, state: LawState, dt: float, s: np.ndarray, ym: np.ndarray,
               yk: np.ndarray, u: np.ndarray, sign_m: float) -> tuple[tuple[float, ...], ...]:
        g = self.gains
        th_m = np.asarray(state.theta_m) + sign_m * dt * np.asarray(g.Gamma) * (ym.T @ s)
        th_k = np.asarray(state.theta_k) + dt * np.asarray(g.gamma_k) * np.einsum(
            "i,kij,j->k", s, yk, u)
        sigma = self.adapt.leakage_per_s
        if sigma > 0.0:
            th_m = th_m - dt * sigma * (np.asarray(state.theta_m) - np.asarray(self.theta_m_nom))
            th_k = th_k - dt * sigma * (np.asarray(state.theta_k) - np.asarray(self.theta_k_nom))
        th_m = np.clip(th_m, self.box_m[0], self.box_m[1])
        th_k = np.clip(th_k, self.box_k[0], self.box_k[1])
        return tuple(float(v) for v in th_k), tuple(float(v) for v in th_m)

    # friction terms (control.friction) ----------------------------------------
    #: the step of the finite difference that gives the estimated Jacobian's rate along
    #: the reference, s (the reflected inertia's J̇ Ẋ term)
    JDOT_STEP_S = 1e-3

    def _friction_ff(self, x: np.ndarray, q: np.ndarray, jt_hat: np.ndarray,
                     xr: np.ndarray, xrdd: np.ndarray, state: LawState
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(actuator-space compensation Y_a θ̂_a, Y_a's diagonals, Y_s's diagonal) at the
        controller's rates: v = Ĵ Ẋ_r and v̇ = Ĵ Ẍ_r + (dĴ/dt) Ẋ_r, the latter a forward
        difference of Ĵ along (Ẋ_r, q̇_r) over :attr:`JDOT_STEP_S` (q̇ = −v for cables,
        v for joints); a step that leaves the model's valid set drops the J̇ term."""
        fr = self._fr
        assert fr is not None
        jh = jt_hat.T
        v = jh @ xr
        vdot = np.zeros(fr.m)
        if fr.inertia:
            vdot = jh @ xrdd
            h = self.JDOT_STEP_S
            qdot = -v if self.robot.actuator_kind == "cable" else v
            try:
                y0, yk = self.robot.jt_terms(x + h * xr, q + h * qdot)
                jt2 = y0 + np.tensordot(np.asarray(state.theta_k), yk, axes=1)
                if np.all(np.isfinite(jt2)):
                    vdot = vdot + ((jt2 - jt_hat).T @ xr) / h
            except ValueError:
                pass
        comp, rows = _fr_comp(fr, np.asarray(state.theta_f, dtype=float), v, vdot)
        return comp, rows, _fr_static(fr, xr)

    def _friction_adapt(self, state: LawState, dt: float, s: np.ndarray, jt_hat: np.ndarray,
                        rows: np.ndarray, ys: np.ndarray
                        ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """One projected adaptation step of the friction estimates (Ĵ s = Ĵᵀᵀ s), and the
        adaptation's new own state."""
        fr = self._fr
        assert fr is not None
        z, mult, aux = _fr_grad(fr, state.fr_aux, dt, jt_hat.T @ s)
        ls, aux = _fr_ls(fr, aux, dt, rows)
        th = _fr_adapt(fr, np.asarray(state.theta_f, dtype=float), dt, rows, ys,
                       z, s, self.adapt.leakage_per_s, np.asarray(fr.theta0), mult, ls)
        return th, aux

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
        q = np.asarray(meas.q, dtype=float)
        y0, yk = self.robot.jt_terms(x, q)
        jt_hat = y0 + np.tensordot(np.asarray(state.theta_k), yk, axes=1)
        ym = self._feedforward_regressor(x, ref)
        w = ym @ np.asarray(state.theta_m) - np.asarray(g.K1) * nu - np.asarray(g.K2) * e
        if self._fr is not None:
            return self._update_friction(t, dt, x, q, ref, state, e, nu, jt_hat, yk, ym, w)
        u, nsat, feasible, cond = self._effort(jt_hat, w)
        hold, until = self._hold(t, nsat, feasible, state)
        if self.adaptive and cond <= self.adapt.max_condition and not hold:
            s = nu + g.rho * np.tanh(e)
            th_k, th_m = self._adapt(state, dt, s, ym, yk, np.asarray(u), -1.0)
        else:
            th_k, th_m = state.theta_k, state.theta_m
        new = LawState(tuple(float(v) for v in a * qc + b * e), th_k, th_m,
                       state.saturations + (nsat > 0), state.infeasible + (not feasible), until,
                       state.theta_f)
        return Command(np.asarray(u), nu, nsat, feasible, cond), new

    def _update_friction(self, t: float, dt: float, x: np.ndarray, q: np.ndarray,
                         ref: Reference, state: LawState, e: np.ndarray, nu: np.ndarray,
                         jt_hat: np.ndarray, yk: np.ndarray, ym: np.ndarray, w: np.ndarray
                         ) -> tuple[Command, LawState]:
        """Theorem 1 with the friction terms (control.friction): the rates are the
        reference's (``desired``) or the observer's Ẋ_d + ν; the static friction joins
        the task-space feedforward, the drive trains' friction and inertia the command in
        actuator space; the kinematic adaptation takes the estimated tension the robot
        receives, u − Y_a θ̂_a."""
        g = self.gains
        fr = self._fr
        assert fr is not None
        xd = np.asarray(ref.xd, dtype=float)
        xr = xd + nu if fr.rate == "observer" else xd
        comp, rows, ys = self._friction_ff(x, q, jt_hat, xr, np.asarray(ref.xdd, dtype=float),
                                           state)
        w = w + ys * np.asarray(state.theta_f[3 * fr.m:])
        u, nsat, feasible, cond = self._effort(jt_hat, w, comp)
        hold, until = self._hold(t, nsat, feasible, state)
        th_f, aux = state.theta_f, state.fr_aux
        if self.adaptive and cond <= self.adapt.max_condition and not hold:
            s = nu + g.rho * np.tanh(e)
            th_k, th_m = self._adapt(state, dt, s, ym, yk, np.asarray(u) - comp, -1.0)
            th_f, aux = self._friction_adapt(state, dt, s, jt_hat, rows, ys)
        else:
            th_k, th_m = state.theta_k, state.theta_m
        a, b = self._coef
        qc = np.asarray(state.qc)
        new = LawState(tuple(float(v) for v in a * qc + b * e), th_k, th_m,
                       state.saturations + (nsat > 0), state.infeasible + (not feasible), until,
                       th_f, aux)
        return Command(np.asarray(u), nu, nsat, feasible, cond), new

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
        comp: np.ndarray | None = None
        fr = self._fr
        if fr is not None:  # the rates: the reference's, or the measured Ẋ ("observer")
            xr = xdot if fr.rate == "observer" else np.asarray(ref.xd, dtype=float)
            comp, rows, ys = self._friction_ff(x, np.asarray(meas.q, dtype=float), jt_hat, xr,
                                               np.asarray(ref.xdd, dtype=float), state)
            w = w + ys * np.asarray(state.theta_f[3 * fr.m:])
        u, nsat, feasible, cond = self._effort(jt_hat, w, comp)
        hold, until = self._hold(t, nsat, feasible, state)
        th_f, aux = state.theta_f, state.fr_aux
        if cond <= self.adapt.max_condition and not hold:
            tau = np.asarray(u) if comp is None else np.asarray(u) - comp
            th_k, th_m = self._adapt(state, dt, s, ym, yk, tau, -1.0)
            if fr is not None:
                th_f, aux = self._friction_adapt(state, dt, s, jt_hat, rows, ys)
        else:
            th_k, th_m = state.theta_k, state.theta_m
        new = LawState(state.qc, th_k, th_m, state.saturations + (nsat > 0),
                       state.infeasible + (not feasible), until, th_f, aux)
        return Command(np.asarray(u), s, nsat, feasible, cond), new


class Theorem1Fast(Law):
    """Theorem 1 for n = 2, m = 3 in scalar Python (the 1 kHz path).

    Requires the robot to provide ``fast_kernels()`` returning
    ``(jt_flat, ym_flat)``: ``jt_flat(x, y, q1, q2, q3) -> (Y0, (Yk_1, …))`` with each
    matrix a row-major 6-tuple, and ``ym_flat(x, y, xd0, xd1, xdd0, xdd1) -> (row0, row1)``
    giving Y_m(Ẍ_d, Ẋ_d, X). The right inverse is Aᵀ(AAᵀ)⁻¹ in closed form and the
    null vector is the cross product of the two rows of A = Ĵᵀ.
    """

    name = "theorem1"
    #: whether the step has the friction terms (:class:`Theorem1FastFriction`)
    friction_terms = False

    def __post_init__(self) -> None:
        super().__post_init__()
        r = self.robot
        if (r.n, r.m) != (2, 3) or not hasattr(r, "fast_kernels"):
            raise ValueError(f"Theorem1Fast needs n=2, m=3 and fast_kernels(); {r.name} has "
                             f"n={r.n}, m={r.m}")
        if self._fr is not None and not self.friction_terms:
            raise ValueError("Theorem1Fast has no friction terms; use Theorem1FastFriction "
                             "(make_law routes there when a friction term is on)")
        self._jt, self._ym = r.fast_kernels()
        g = self.gains
        self._k = (g.K1[0], g.K1[1], g.K2[0], g.K2[1], g.delta, g.rho)
        c = self.effort
        self._eff = (c.u_min, c.u_max, c.mu1, c.mu2, c.limit_lo, c.limit_hi)
        self._adapt_consts = (g.gamma_k, g.Gamma, self.box_k[0], self.box_k[1], self.box_m[0],
                              self.box_m[1])
        ad = self.adapt
        self._guard = (ad.max_condition, ad.on_saturation == "freeze", ad.hold_after_clip_s,
                       ad.leakage_per_s, self.theta_k_nom, self.theta_m_nom)

    def _front(self, meas: Measurement, ref: Reference, state: LawState) -> tuple:  # type: ignore[type-arg]
        """The cycle up to the effort: (e0, e1, ν0, ν1, x0, x1, the measured q, Y_k's
        flats, Ĵᵀ's six entries, Y_m's rows, w0, w1, the Gram entries p00, p01, p11, det,
        cond), in scalar arithmetic in the order of the numpy law (equal to ~1e-15); the
        helpers of control.flat23 are inlined or unrolled (1 kHz path)."""
        k10, k11, k20, k21, delta, _ = self._k
        x = meas.x
        x0 = float(x[0])
        x1 = float(x[1])
        rx = ref.x
        e0 = x0 - rx[0]
        e1 = x1 - rx[1]
        qc0, qc1 = state.qc
        nu0 = qc0 + delta * e0
        nu1 = qc1 + delta * e1
        q = meas.q
        y0, yks = self._jt(x0, x1, float(q[0]), float(q[1]), float(q[2]))
        th_k = state.theta_k
        a: tuple[float, ...]
        if len(th_k) == 2:  # jt_hat, unrolled
            t1, t2 = th_k
            k1, k2 = yks
            a = (y0[0] + t1 * k1[0] + t2 * k2[0], y0[1] + t1 * k1[1] + t2 * k2[1],
                 y0[2] + t1 * k1[2] + t2 * k2[2], y0[3] + t1 * k1[3] + t2 * k2[3],
                 y0[4] + t1 * k1[4] + t2 * k2[4], y0[5] + t1 * k1[5] + t2 * k2[5])
        else:
            a = tuple(jt_hat(y0, yks, th_k))
        a0, a1, a2, a3, a4, a5 = a
        rxd, rxdd = ref.xd, ref.xdd
        ym0, ym1 = self._ym(x0, x1, rxd[0], rxd[1], rxdd[0], rxdd[1])
        w0 = -k10 * nu0 - k20 * e0
        w1 = -k11 * nu1 - k21 * e1
        for yv0, yv1, th in zip(ym0, ym1, state.theta_m, strict=True):
            w0 += yv0 * th
            w1 += yv1 * th
        # gram(a), inlined
        p00 = a0 * a0 + a1 * a1 + a2 * a2
        p01 = a0 * a3 + a1 * a4 + a2 * a5
        p11 = a3 * a3 + a4 * a4 + a5 * a5
        det = p00 * p11 - p01 * p01
        # cond = σ_max/σ_min = λ_max/√det of A Aᵀ (condition_from_gram, inlined: 1 kHz)
        dd = p00 - p11
        cond = (0.5 * (p00 + p11 + math.sqrt(dd * dd + 4.0 * p01 * p01)) / math.sqrt(det)
                if det > 0.0 else math.inf)
        return (e0, e1, nu0, nu1, x0, x1, q, yks, a, ym0, ym1, w0, w1, p00, p01, p11, det,
                cond)

    def update(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: LawState) -> tuple[Command, LawState]:
        (e0, e1, nu0, nu1, _, _, _, yks, a, ym0, ym1, w0, w1, p00, p01, p11, det,
         cond) = self._front(meas, ref, state)
        rho = self._k[5]
        qc0, qc1 = state.qc
        th_k, th_m = state.theta_k, state.theta_m
        max_cond, freeze, hold_s = self._guard[:3]
        ca, cb = self._coef
        cond, invert = condition_guard(cond, max_cond)
        if not invert:
            return self._no_inverse(t, state, e0, e1, nu0, nu1, cond)
        u_min, u_max, mu1, mu2, lim_lo, lim_hi = self._eff
        r0, r1, r2, feasible = distribute3(*self._min_norm_and_null(a, w0, w1, p00, p01, p11,
                                                                    det),
                                           u_min, u_max, mu1, mu2)
        (r0, r1, r2), nsat = saturate((r0, r1, r2), lim_lo, lim_hi)
        hold, until = adaptation_hold(t, nsat > 0 or not feasible, state.hold_until_s, freeze,
                                      hold_s)
        if self.adaptive and not hold:
            s0 = nu0 + rho * math.tanh(e0)
            s1 = nu1 + rho * math.tanh(e1)
            th_k_new, th_m_new = self._adapt_km(dt, s0, s1, th_k, yks, th_m, ym0, ym1, r0, r1,
                                                r2)
        else:
            th_k_new, th_m_new = th_k, th_m
        new = LawState((ca * qc0 + cb * e0, ca * qc1 + cb * e1), th_k_new, th_m_new,
                       state.saturations + (nsat > 0), state.infeasible + (not feasible), until)
        return Command([r0, r1, r2], (nu0, nu1), nsat, feasible, cond), new  # type: ignore[arg-type]

    def _no_inverse(self, t: float, state: LawState, e0: float, e1: float, nu0: float,
                    nu1: float, cond: float) -> tuple[Command, LawState]:
        """A cycle the conditioning guard stops: the lowest admissible effort, no inverse
        formed, every estimate (and the friction adaptation's state) kept, the observer
        stepped, and the hold started as after a clipped cycle (Law._hold)."""
        _, freeze, hold_s = self._guard[:3]
        ca, cb = self._coef
        qc0, qc1 = state.qc
        until = adaptation_hold(t, True, state.hold_until_s, freeze, hold_s)[1]
        new = LawState((ca * qc0 + cb * e0, ca * qc1 + cb * e1), state.theta_k,
                       state.theta_m, state.saturations, state.infeasible + 1, until,
                       state.theta_f, state.fr_aux)
        return Command(list(self._safe_u), (nu0, nu1), 0, False, cond), new  # type: ignore[arg-type]

    @staticmethod
    def _min_norm_and_null(a: tuple[float, ...], w0: float, w1: float, p00: float,
                           p01: float, p11: float, det: float
                           ) -> tuple[float, float, float, float, float, float]:
        """(the minimum-norm effort Aᵀ(AAᵀ)⁻¹ w, the null vector: the cross product of A's
        rows), A = Ĵᵀ by its six entries: :func:`control.tension.distribute3`'s inputs."""
        a0, a1, a2, a3, a4, a5 = a
        z0 = (p11 * w0 - p01 * w1) / det
        z1 = (p00 * w1 - p01 * w0) / det
        return (a0 * z0 + a3 * z1, a1 * z0 + a4 * z1, a2 * z0 + a5 * z1,
                a1 * a5 - a2 * a4, a2 * a3 - a0 * a5, a0 * a4 - a1 * a3)

    def _adapt_km(self, dt: float, s0: float, s1: float, th_k: tuple[float, ...],
                  yks: tuple, th_m: tuple[float, ...], ym0: tuple, ym1: tuple,  # type: ignore[type-arg]
                  r0: float, r1: float, r2: float
                  ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """One projected step of the kinematic and dynamic estimates at the tracking
        variable (s0, s1) and the effort (r0, r1, r2) the robot receives."""
        sigma, nom_k, nom_m = self._guard[3:]
        gk, gm, kl, kh, ml, mh = self._adapt_consts
        th_k_new: tuple[float, ...]
        th_m_new: tuple[float, ...]
        if sigma:
            new_k = []
            for th, yk, gi, lo, hi, nom in zip(th_k, yks, gk, kl, kh, nom_k, strict=True):  # type: ignore[arg-type]
                v = th + dt * gi * (s0 * (yk[0] * r0 + yk[1] * r1 + yk[2] * r2)
                                    + s1 * (yk[3] * r0 + yk[4] * r1 + yk[5] * r2))
                v -= dt * sigma * (th - nom)
                new_k.append(lo if v < lo else hi if v > hi else v)
            new_m = []
            for th, yv0, yv1, gj, lo, hi, nom in zip(th_m, ym0, ym1, gm, ml, mh, nom_m,  # type: ignore[arg-type]
                                                     strict=True):
                v = th - dt * gj * (yv0 * s0 + yv1 * s1)
                v -= dt * sigma * (th - nom)
                new_m.append(lo if v < lo else hi if v > hi else v)
            th_k_new, th_m_new = tuple(new_k), tuple(new_m)
        else:  # the same updates as comprehensions (no σ-modification)
            th_k_new = tuple([
                lo if (v := th + dt * gi * (s0 * (yk[0] * r0 + yk[1] * r1 + yk[2] * r2)
                                            + s1 * (yk[3] * r0 + yk[4] * r1 + yk[5] * r2))
                       ) < lo else hi if v > hi else v
                for th, yk, gi, lo, hi in zip(th_k, yks, gk, kl, kh, strict=True)])
            th_m_new = tuple([
                lo if (v := th - dt * gj * (yv0 * s0 + yv1 * s1)) < lo else hi if v > hi else v
                for th, yv0, yv1, gj, lo, hi in zip(th_m, ym0, ym1, gm, ml, mh, strict=True)])
        return th_k_new, th_m_new


class Theorem1FastFriction(Theorem1Fast):
    """Theorem 1 with the friction terms (:mod:`control.friction`) for n = 2, m = 3 in
    scalar Python: the 1 kHz path of the Kamal-ol-molk's ``theorem1_friction`` (and, with
    the adaptation off, ``nominal_friction``).

    The operations of :meth:`Theorem1._update_friction` and of the functions of
    :mod:`control.friction` it calls, written on scalars in their order (the generic
    numpy law stays the reference; the two agree to ~1e-12 cycle for cycle, which
    ``tests/control/test_friction_fast.py`` checks over closed-loop runs with every term
    on). The least-squares gain's eigenvalue clip is the closed form of a symmetric 2 × 2
    matrix, as in :func:`control.friction.ls_gain`.
    """

    friction_terms = True

    def __post_init__(self) -> None:
        super().__post_init__()
        fr = self._fr
        if fr is None:
            raise ValueError("Theorem1FastFriction needs a friction term on; Theorem1Fast is "
                             "the law without them")
        m = fr.m
        self._fr_mask = tuple(float(v) for v in fr.mask())
        self._fr_aux = aux_size(fr)
        self._fr_aux0 = tuple(float(v) for v in _fr_aux0(fr)) if self._fr_aux else ()
        self._fr_gh = (math.sqrt(fr.gain[0]), math.sqrt(fr.gain[m]))

    def update(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: LawState) -> tuple[Command, LawState]:
        (e0, e1, nu0, nu1, x0, x1, q, yks, a, ym0, ym1, w0, w1, p00, p01, p11, det,
         cond) = self._front(meas, ref, state)
        a0, a1, a2, a3, a4, a5 = a
        fr = self._fr
        assert fr is not None
        th_f = state.theta_f
        rxd = ref.xd
        xr0, xr1 = ((rxd[0] + nu0, rxd[1] + nu1) if fr.rate == "observer"
                    else (float(rxd[0]), float(rxd[1])))
        # v = Ĵ Ẋ_r and v̇ = Ĵ Ẍ_r + (dĴ/dt) Ẋ_r (Law._friction_ff)
        v = (a0 * xr0 + a3 * xr1, a1 * xr0 + a4 * xr1, a2 * xr0 + a5 * xr1)
        vdot: tuple[float, ...] = (0.0, 0.0, 0.0)
        if fr.inertia:
            rxdd = ref.xdd
            vdot = (a0 * rxdd[0] + a3 * rxdd[1], a1 * rxdd[0] + a4 * rxdd[1],
                    a2 * rxdd[0] + a5 * rxdd[1])
            vdot = self._jdot_term(x0, x1, q, v, xr0, xr1, state.theta_k, a, vdot)
        if fr.drive:
            r_c = tuple(math.tanh(vi / fr.width) for vi in v)
            r_v = v
        else:
            r_c = r_v = (0.0, 0.0, 0.0)
        r_j = vdot if fr.inertia else (0.0, 0.0, 0.0)
        comp = tuple(r_c[i] * th_f[i] + r_v[i] * th_f[3 + i] + r_j[i] * th_f[6 + i]
                     for i in range(3))
        if fr.static:
            ys0, ys1 = math.tanh(xr0 / fr.static_width), math.tanh(xr1 / fr.static_width)
        else:
            ys0 = ys1 = 0.0
        w0 = w0 + ys0 * th_f[9]
        w1 = w1 + ys1 * th_f[10]
        max_cond, freeze, hold_s = self._guard[:3]
        ca, cb = self._coef
        qc0, qc1 = state.qc
        cond, invert = condition_guard(cond, max_cond)
        if not invert:
            return self._no_inverse(t, state, e0, e1, nu0, nu1, cond)
        base = self._min_norm_and_null(a, w0, w1, p00, p01, p11, det)
        u_min, u_max, mu1, mu2, lim_lo, lim_hi = self._eff
        r0, r1, r2, feasible = distribute3(*base, u_min, u_max, mu1, mu2)
        u = (r0 + comp[0], r1 + comp[1], r2 + comp[2])
        if any(not lo <= ui <= hi for ui, lo, hi in zip(u, lim_lo, lim_hi, strict=True)):
            # the tension bounds u + offset can still meet (Law._effort)
            u_lo = max(u_min, max(lo - c for lo, c in zip(lim_lo, comp, strict=True)))
            u_hi = min(u_max, min(hi - c for hi, c in zip(lim_hi, comp, strict=True)))
            if u_lo < u_hi:
                r0, r1, r2, feasible = distribute3(*base, u_lo, u_hi, mu1, mu2)
                u = (r0 + comp[0], r1 + comp[1], r2 + comp[2])
        (u0, u1, u2), nsat = saturate(u, lim_lo, lim_hi)
        hold, until = adaptation_hold(t, nsat > 0 or not feasible, state.hold_until_s, freeze,
                                      hold_s)
        th_k, th_m, aux = state.theta_k, state.theta_m, state.fr_aux
        if self.adaptive and not hold:
            rho = self._k[5]
            s0 = nu0 + rho * math.tanh(e0)
            s1 = nu1 + rho * math.tanh(e1)
            th_k, th_m = self._adapt_km(dt, s0, s1, th_k, yks, th_m, ym0, ym1, u0 - comp[0],
                                        u1 - comp[1], u2 - comp[2])
            js = (a0 * s0 + a3 * s1, a1 * s0 + a4 * s1, a2 * s0 + a5 * s1)
            th_f, aux = self._friction_step(dt, th_f, aux, js, (r_c, r_v, r_j), (ys0, ys1),
                                            (s0, s1))
        new = LawState((ca * qc0 + cb * e0, ca * qc1 + cb * e1), th_k, th_m,
                       state.saturations + (nsat > 0), state.infeasible + (not feasible), until,
                       th_f, aux)
        return Command([u0, u1, u2], (nu0, nu1), nsat, feasible, cond), new  # type: ignore[arg-type]

    def _jdot_term(self, x0: float, x1: float, q: Vector, v: tuple[float, ...], xr0: float,
                   xr1: float, th_k: tuple[float, ...], a: tuple[float, ...],
                   vdot: tuple[float, ...]) -> tuple[float, ...]:
        """v̇ plus the estimated Jacobian's rate along the reference, a forward difference
        over :attr:`Law.JDOT_STEP_S` (a step that leaves the model's valid set or gives a
        non-finite Ĵᵀ drops it)."""
        h = self.JDOT_STEP_S
        sign = -1.0 if self.robot.actuator_kind == "cable" else 1.0
        try:
            y0, yks = self._jt(x0 + h * xr0, x1 + h * xr1, float(q[0]) + h * sign * v[0],
                               float(q[1]) + h * sign * v[1], float(q[2]) + h * sign * v[2])
        except ValueError:
            return vdot
        b = jt_hat(y0, yks, th_k)
        if not all(math.isfinite(bj) for bj in b):
            return vdot
        return tuple(vdot[i] + ((b[i] - a[i]) * xr0 + (b[3 + i] - a[3 + i]) * xr1) / h
                     for i in range(3))

    def _friction_step(self, dt: float, th_f: tuple[float, ...], aux: tuple[float, ...],
                       js: tuple[float, ...], rows: tuple[tuple[float, ...], ...],
                       ys: tuple[float, float], s: tuple[float, float]
                       ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """One projected step of the friction estimates and the adaptation's own state:
        :func:`control.friction.gradient_signal`, :func:`~control.friction.ls_gain` and
        :func:`~control.friction.adapt` on scalars."""
        fr = self._fr
        assert fr is not None
        r_c, r_v, r_j = rows
        size = self._fr_aux
        if size:
            st = list(aux) if len(aux) == size else list(self._fr_aux0)
            tau = fr.gradient_filter_s
            kz = min(1.0, dt / tau) if tau > 0.0 else 0.0
            kr = min(1.0, dt / fr.boost_time_s)
            lev4 = fr.boost_level ** 4
            z, mult = [0.0] * 3, [1.0] * 3
            for i in range(3):
                zi = st[i] + kz * (js[i] - st[i]) if tau > 0.0 else js[i]
                ri = st[3 + i] + kr * (zi * zi - st[3 + i])
                st[i], st[3 + i], z[i] = zi, ri, zi
                if fr.boost > 1.0:
                    mult[i] = 1.0 + (fr.boost - 1.0) * ri * ri / (ri * ri + lev4)
        else:
            st, z, mult = [], list(js), [1.0] * 3
        gain = fr.gain
        step = [0.0] * 11
        for i in range(3):
            step[i] = gain[i] * mult[i] * (r_c[i] * z[i])
            step[3 + i] = gain[3 + i] * mult[i] * (r_v[i] * z[i])
            step[6 + i] = gain[6 + i] * mult[i] * (r_j[i] * z[i])
        step[9] = gain[9] * (ys[0] * s[0])
        step[10] = gain[10] * (ys[1] * s[1])
        if ls_on(fr):
            gc, gv = self._fr_gh
            lam = fr.ls_forget_per_s
            for i in range(3):
                j = 6 + 3 * i
                q11, q12, q22 = st[j], st[j + 1], st[j + 2]
                p0, p1 = r_c[i] * gc, r_v[i] * gv
                qp0, qp1 = q11 * p0 + q12 * p1, q12 * p0 + q22 * p1
                k = fr.ls_rate / (1.0 + fr.ls_norm * (p0 * qp0 + p1 * qp1))
                q11 = q11 + dt * (lam * q11 - k * qp0 * qp0)
                q12 = q12 + dt * (lam * q12 - k * qp0 * qp1)
                q22 = q22 + dt * (lam * q22 - k * qp1 * qp1)
                q11, q12, q22 = _clip_eigenvalues2(q11, q12, q22, fr.ls_floor, fr.ls_ceiling)
                st[j], st[j + 1], st[j + 2] = q11, q12, q22
                g0, g1 = r_c[i] * z[i], r_v[i] * z[i]
                step[i] = (q11 * (gc * gc) * g0 + q12 * (gc * gv) * g1) * mult[i]
                step[3 + i] = (q12 * (gc * gv) * g0 + q22 * (gv * gv) * g1) * mult[i]
        sigma = self.adapt.leakage_per_s
        out = []
        for th, st_i, mk, nom, lo, hi in zip(th_f, step, self._fr_mask, fr.theta0, fr.lo,
                                             fr.hi, strict=True):
            val = th - dt * st_i * mk
            if sigma > 0.0:
                val = val - dt * sigma * (th - nom) * mk
            out.append(lo if val < lo else hi if val > hi else val)
        return tuple(out), tuple(st)


def make_law(name: str, robot: RobotModel, gains: Gains, effort: EffortConfig,
             theta_k0: Vector, theta_m0: Vector, box_k: tuple[Vector, Vector],
             box_m: tuple[Vector, Vector], fast: bool = True,
             adapt: AdaptConfig | None = None, theta_k_nom: Vector | None = None,
             theta_m_nom: Vector | None = None, friction: FrictionTerms | None = None) -> Law:
    """Build the law ``name`` (one of :data:`LAWS`).

    ``fast`` selects the scalar step where the robot allows it (n = 2, m = 3 and
    ``fast_kernels``): :class:`Theorem1Fast` for theorem1, :class:`Theorem1FastFriction`
    for theorem1 and nominal with a friction term on (``fast=False``: the generic numpy
    :class:`Theorem1`, the reference the scalar steps are tested against); ``adapt``
    (default :class:`AdaptConfig`), the nominal values and ``friction``
    (:class:`control.friction.FrictionTerms`) are passed on.
    The names of :data:`FRICTION_LAWS` are Theorem 1, Remark 1 and the non-adaptive law
    whose ``friction`` must have a term on (the comparison lists Theorem 1 with and
    without its friction terms by these names).

    Raises:
        ValueError: unknown name (lists the allowed ones) or gains of the wrong shape.
    """
    bk = (tuple(map(float, box_k[0])), tuple(map(float, box_k[1])))
    bm = (tuple(map(float, box_m[0])), tuple(map(float, box_m[1])))
    args = (robot, gains, effort, tuple(map(float, theta_k0)), tuple(map(float, theta_m0)),
            bk, bm)
    kw = {"adapt": adapt or AdaptConfig(),
          "theta_k_nom": None if theta_k_nom is None else tuple(map(float, theta_k_nom)),
          "theta_m_nom": None if theta_m_nom is None else tuple(map(float, theta_m_nom)),
          "friction": friction}
    with_friction = friction is not None and friction.active
    scalar = fast and (robot.n, robot.m) == (2, 3) and hasattr(robot, "fast_kernels")
    if name in FRICTION_LAWS:
        if not with_friction:
            raise ValueError(f"{name} needs a friction term on (friction.drive, "
                             "friction.inertia or friction.static)")
        base = FRICTION_LAWS[name]
        law: Law
        if scalar and base in ("theorem1", "nominal"):
            law = Theorem1FastFriction(*args, **kw)  # type: ignore[arg-type]
            law.adaptive = base == "theorem1"
        else:
            cls = {"theorem1": Theorem1, "remark1": Remark1, "nominal": Nominal}[base]
            law = cls(*args, **kw)  # type: ignore[arg-type]
        law.name = name
        return law
    if name == "theorem1":
        if scalar and with_friction:
            return Theorem1FastFriction(*args, **kw)  # type: ignore[arg-type]
        if scalar:
            kw.pop("friction")
            return Theorem1Fast(*args, **kw)  # type: ignore[arg-type]
        return Theorem1(*args, **kw)  # type: ignore[arg-type]
    if name == "nominal":
        return Nominal(*args, **kw)  # type: ignore[arg-type]
    if name == "remark1":
        return Remark1(*args, **kw)  # type: ignore[arg-type]
    if name == "pd":
        return PD(*args, **kw)  # type: ignore[arg-type]
    raise ValueError(f"controller={name!r} unknown; allowed: {', '.join(LAWS)}")
