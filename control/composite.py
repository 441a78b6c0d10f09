"""The composite corrective term for elastic cables: any rigid law plus fast-mode damping.

With elastic cables and a winch of inertia J on a drum of radius r, each cable is a
spring of stiffness k = EA/L between the drum (a mass m_d = J/r² on the cable's axis)
and the end effector. Write l_m for the length the drum has paid out (what the encoders
read) and l for the geometric length from the pulley to the end effector; the stretch is
δ = l − l_m and the tension T = k δ + c δ̇. The drum obeys m_d l̈_m = T − u (the motor's
effort u reels cable in, the tension pulls it out), so

    m_d δ̈ + c δ̇ + k δ = u + m_d l̈ − ... ,

a lightly damped spring-mass mode per cable (c is the rope's own damping) at
ω_f = √(k/m_d), about 10 Hz on the Kamal-ol-molk with its lab drums. In the
singular-perturbation view of elastic cable robots (ε² ∝ 1/k), the *slow* subsystem,
obtained at δ on its quasi-static manifold, is the rigid robot (with the drums' reflected
inertia), and the *fast* subsystem is this mode along the stretch. A composite law is the
rigid (slow) law plus a term on the fast variable:

    u = u_rigid + K_f (l̇_m − l̇),

K_f in N·s/m. Put in the drum's equation, it adds K_f to the rope's damping,
m_d δ̈ + (c + K_f) δ̇ + k δ = …, so the fast subsystem becomes exponentially stable
with damping ratio (c + K_f)/(2√(k m_d)) (Tikhonov: for k large enough the full system's
trajectories then stay within O(ε) of the slow system's). With the exact kinematic rate
the term vanishes on the slow manifold (δ̇ = 0); with the rate the controller can form
it does not quite (below). The sign: a cable that is being stretched (l̇ > l̇_m) gets
*less* motor effort, so the drum follows the cable instead of ringing against it.

The rates come only from what the controller has:

* **motor side** l̇_m: the encoder readings differentiated (backward difference over the
  control period) and low-passed at ``bandwidth_hz`` (first order, exact discretisation
  a = exp(−2π f dt)); the encoders' quantisation is what limits this bandwidth;
* **kinematic** l̇ = s Ĵ Ẋ̂ with s = −1 for cables (:mod:`control.estimation`: q̇ = −J Ẋ,
  Jᵀ u the pulling force) and Ĵᵀ = Y0 + Σ θ̂_k,i Y_k,i at the estimated pose and the law's
  current kinematic estimates, low-passed by the same filter so that the two rates have the
  same phase. Ẋ̂ is chosen by ``kinematic_source``:

  - ``"reference"`` (the default): Ẋ_d, the velocity of the slow solution the rigid law
    tracks. The term is then motor-side damping about the desired cable-length rate: it
    damps the drum-on-cable mode, and on the slow manifold (δ̇ = 0, l̇_m = −J Ẋ) it is
    an extra velocity-error feedback −K_f Jᵀ(J Ẋ − Ĵ Ẋ_d) taken from the encoders at the
    loop's rate, which rejects the drum's inertial force m_d l̈ that the rigid model lacks
    (an error of about m_d l̈ /(K_f ω) instead of m_d l̈ / K2). The slow subsystem is then
    the rigid law plus that damping, not the rigid law alone;
  - ``"observer"``: Ẋ_d + ν, the estimated velocity of observer (8) (a measured velocity
    for a law that reads one). The term then vanishes on the slow manifold up to the
    observer's lag, as the singular-perturbation argument has it, but ν is the filtered
    derivative δ s/(s + δ) X̃, which tends to δ X̃ above δ: the term then feeds the task
    error back *positively* with a stiffness K_f δ JᵀĴ (4.7–8.6·10⁴ N/m on the
    Kamal-ol-molk at K_f = 100 N·s/m, δ = 100 1/s, against K2 = 50 N/m), and the
    measured runs fault or get worse (docs/paper/elastic-cables.md). It is kept to
    reproduce that measurement.

  The estimator's pose itself (the camera sample propagated with the encoders) is not
  used: between frames it moves with the drums, so its rate equals the motor-side rate
  in Ĵ's range, and each camera frame's correction differentiated is a spike of the camera
  noise over one period.

The wrapper keeps the wrapped law's interface (``init_state``/``update``, its attributes
through delegation); its state carries the wrapped law's and exposes the fields the loop
reads (``theta_k``, ``theta_m``, ``saturations``, ``hold_until_s``, …).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from control.tension import saturate
from control.types import Command, Measurement, Reference

#: where the kinematic cable-length rate comes from (module docstring): ``reference``:
#: the desired task velocity Ẋ_d at the estimated pose through Ĵ; ``observer``: Ẋ_d + ν
KINEMATIC_SOURCES = ("reference", "observer")


class CompositeState(NamedTuple):
    """The wrapped law's state plus the rate filters' (immutable).

    Attributes:
        inner: the wrapped law's state.
        q_prev: the previous encoder reading (m), for the backward difference.
        rate_motor: the filtered motor-side cable-length rate l̇_m, m/s.
        rate_kin: the filtered kinematic cable-length rate l̇, m/s.
    """

    inner: Any
    q_prev: tuple[float, ...]
    rate_motor: tuple[float, ...]
    rate_kin: tuple[float, ...]

    # the fields the loop and the reports read, from the wrapped law's state
    @property
    def qc(self) -> Any:
        return self.inner.qc

    @property
    def theta_k(self) -> tuple[float, ...]:
        return self.inner.theta_k  # type: ignore[no-any-return]

    @property
    def theta_m(self) -> tuple[float, ...]:
        return self.inner.theta_m  # type: ignore[no-any-return]

    @property
    def saturations(self) -> int:
        return self.inner.saturations  # type: ignore[no-any-return]

    @property
    def infeasible(self) -> int:
        return self.inner.infeasible  # type: ignore[no-any-return]

    @property
    def hold_until_s(self) -> float:
        return self.inner.hold_until_s  # type: ignore[no-any-return]

    @property
    def theta_f(self) -> tuple[float, ...]:
        return getattr(self.inner, "theta_f", ())


class Composite:
    """A rigid law plus the composite corrective term u += K_f (l̇_m − l̇) (module docstring).

    Args:
        inner: the wrapped law (any of :data:`control.laws.LAWS`, or a compiled equivalent
            with the same ``init_state``/``update``); its robot must have cables.
        gain_n_s_per_m: K_f, N·s/m, ≥ 0 (0 returns the wrapped law's command unchanged).
        bandwidth_hz: the rate filters' bandwidth, Hz, > 0.
        kinematic_source: where Ẋ̂ of the kinematic rate comes from, one of
            :data:`KINEMATIC_SOURCES` (module docstring).

    Raises:
        ValueError: a gain or bandwidth out of range, or a robot without cables.
    """

    def __init__(self, inner: Any, gain_n_s_per_m: float, bandwidth_hz: float,
                 kinematic_source: str = "reference") -> None:
        if kinematic_source not in KINEMATIC_SOURCES:
            raise ValueError(f"composite kinematic_rate={kinematic_source!r} unknown; allowed: "
                             f"{', '.join(KINEMATIC_SOURCES)}")
        if not (math.isfinite(gain_n_s_per_m) and gain_n_s_per_m >= 0.0):
            raise ValueError(f"composite gain={gain_n_s_per_m!r} must be finite and >= 0 N·s/m")
        if not (math.isfinite(bandwidth_hz) and bandwidth_hz > 0.0):
            raise ValueError(f"composite rate_bandwidth_hz={bandwidth_hz!r} must be finite "
                             "and > 0 Hz")
        if inner.robot.actuator_kind != "cable":
            raise ValueError(f"the composite term is for elastic cables; {inner.robot.name} "
                             f"has {inner.robot.actuator_kind} actuators")
        self.inner = inner
        self.gain_n_s_per_m = float(gain_n_s_per_m)
        self.bandwidth_hz = float(bandwidth_hz)
        self.kinematic_source = kinematic_source
        self.name = f"{inner.name}+composite"

    def __getattr__(self, attr: str) -> Any:
        # everything else (robot, gains, effort, theta_k0, boxes, identified_k, ...) is the
        # wrapped law's; only called for attributes this object does not have
        if attr == "inner":
            raise AttributeError(attr)
        return getattr(self.inner, attr)

    def init_state(self, t: float, dt: float, meas: Measurement, ref: Reference) -> CompositeState:
        """The wrapped law's initial state, the rates at rest."""
        inner = self.inner.init_state(t, dt, meas, ref)
        zero = tuple(0.0 for _ in meas.q)
        return CompositeState(inner, tuple(float(v) for v in meas.q), zero, zero)

    def kinematic_rate(self, meas: Measurement, ref: Reference, nu: Any,
                       theta_k: Any) -> np.ndarray:
        """l̇ = −Ĵ Ẋ̂ (m/s per cable) at the estimated pose and the law's kinematic estimates:
        Ẋ̂ = Ẋ_d (``reference``), or the measured velocity for a law that reads one, else
        Ẋ_d + ν of observer (8) (``observer``)."""
        robot = self.inner.robot
        x = np.asarray(meas.x, dtype=float)
        if self.kinematic_source == "reference":
            xdot = np.asarray(ref.xd, dtype=float)
        elif getattr(self.inner, "uses_velocity", False) and meas.xdot is not None:
            xdot = np.asarray(meas.xdot, dtype=float)
        else:
            xdot = np.asarray(ref.xd, dtype=float) + np.asarray(nu, dtype=float)
        y0, yk = robot.jt_terms(x, np.asarray(meas.q, dtype=float))
        jt = y0 + np.tensordot(np.asarray(theta_k, dtype=float), yk, axes=1)  # n × m
        return -(jt.T @ xdot)  # type: ignore[no-any-return]

    def correction(self, rate_motor: Any, rate_kin: Any) -> np.ndarray:
        """K_f (l̇_m − l̇), N per cable: the term alone, from the two rates in m/s."""
        return self.gain_n_s_per_m * (np.asarray(rate_motor, dtype=float)
                                      - np.asarray(rate_kin, dtype=float))

    def update(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: CompositeState) -> tuple[Command, CompositeState]:
        """The wrapped law's command plus the corrective term, saturated again."""
        cmd, inner = self.inner.update(t, dt, meas, ref, state.inner)
        if self.gain_n_s_per_m == 0.0:
            return cmd, CompositeState(inner, state.q_prev, state.rate_motor, state.rate_kin)
        a = math.exp(-2.0 * math.pi * self.bandwidth_hz * dt)
        q = np.asarray(meas.q, dtype=float)
        raw_m = (q - np.asarray(state.q_prev)) / dt
        # the kinematic rate at the estimates this command was computed with
        raw_k = self.kinematic_rate(meas, ref, cmd.nu, state.inner.theta_k)
        rm = a * np.asarray(state.rate_motor) + (1.0 - a) * raw_m
        rk = a * np.asarray(state.rate_kin) + (1.0 - a) * raw_k
        u = np.asarray(cmd.u, dtype=float) + self.correction(rm, rk)
        eff = self.inner.effort
        u_sat, nsat = saturate([float(v) for v in u], eff.limit_lo, eff.limit_hi)
        out = Command(np.asarray(u_sat), cmd.nu, max(int(cmd.saturated), nsat), cmd.feasible,
                      cmd.condition)
        return out, CompositeState(inner, tuple(float(v) for v in q),
                                   tuple(float(v) for v in rm), tuple(float(v) for v in rk))
