"""Drive-train friction, reflected drive inertia and end-effector static friction in the
adaptive law (docs/paper/friction.md).

Each actuator's effort reaches the robot less its drive train's friction and the
inertia of its winch (motor, gear, drum) or joint motor:

    τ_i = u_i − F_c,i sgn(v_i) − F_v,i v_i − m_d,i v̇_i,

with v = J Ẋ the actuator's *power-conjugate* rate (uᵀ J Ẋ is the power the efforts
deliver): v = −l̇ for a cable (its tension pulls the end effector toward the anchor, so a
cable paid out moves against its effort) and v = θ̇ for a joint. This is the plant's sign
convention (docs/simulation/plant-effects.md: a cable's tension is u + F(l̇), a joint's
torque u − F(θ̇)) written once for both kinds. m_d,i is the drive's inertia reflected to
the actuator's axis (J/r² at a drum, kg; J at a joint, kg·m²). Remark 2's static
friction acts at the end effector, F_s,j sgn(Ẋ_j) per task axis.

Everything is linear in θ_f = [F_c (m), F_v (m), m_d (m), F_s (n)], so it joins the
regressor of Theorem 1: the law commands u = (distributed tension) + Y_a θ̂_a, where
Y_a = [diag sgn_ε(v), diag v, diag v̇] is the actuator-space regressor, and adds
Y_s θ̂_s = diag sgn_ε(Ẋ) θ̂_s to the task-space feedforward. The rates come from what the
controller has (:data:`RATES`): the reference's rate mapped through the *estimated*
Jacobian (``desired``), or the observer's estimate Ẋ_d + ν (``observer``; Remark 1: its
measured Ẋ). The sign is smoothed, sgn_ε(v) = tanh(v/ε).

The adaptation follows from the Lyapunov function of Theorem 1 with
½ θ̃_fᵀ Γ_f⁻¹ θ̃_f added (docs/paper/friction.md):

    dθ̂_a/dt = −Γ_a Y_aᵀ (Ĵ s),   dθ̂_s/dt = −Γ_s Y_sᵀ s,

each estimate then projected into its box (absolute units, nominal ± half-width, and
never below 0: friction and inertia are not negative).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: where the law takes the rates of its friction regressor from
RATES = ("desired", "observer")
#: the blocks of θ_f, in order, and what each is per
BLOCKS = ("coulomb", "viscous", "inertia", "static")


@dataclass(frozen=True)
class FrictionTerms:
    """Which friction terms the law carries, their initial values, boxes and gains.

    Every vector is in the layout of :data:`BLOCKS`: m Coulomb values (N at a cable,
    N·m at a joint), m viscous (N·s/m, N·m·s/rad), m reflected inertias (kg, kg·m²), n
    static-friction values (N or N·m per task axis). A block that is off keeps its
    estimate at its initial value with no regressor column (it contributes nothing).

    Attributes:
        m, n: actuators and task axes.
        drive: Coulomb and viscous friction per actuator on.
        inertia: reflected drive inertia per actuator on.
        static: Remark 2's end-effector static friction per task axis on.
        width: ε of the actuators' sgn_ε(v) = tanh(v/ε), m/s at a cable (rad/s at a joint).
        static_width: ε of the task axes' sgn_ε(Ẋ), m/s or rad/s.
        rate: where the rates come from (:data:`RATES`).
        theta0: initial estimates (3m + n).
        lo, hi: projection box (3m + n).
        gain: adaptation gains (3m + n), ≥ 0.
    """

    m: int
    n: int
    drive: bool
    inertia: bool
    static: bool
    width: float
    static_width: float
    rate: str
    theta0: tuple[float, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]
    gain: tuple[float, ...]
    #: τ of the first-order low-pass on Ĵ s before it meets the regressor, s (0: off)
    gradient_filter_s: float = 0.0
    #: error-scheduled gain: the actuator blocks' gains are ``gain`` × (1 + (boost − 1)
    #: r²/(r² + δ⁴)), r the mean square of the filtered Ĵ s over ``boost_time_s``, δ =
    #: ``boost_level`` (m/s at a cable, rad/s at a joint); 1: off
    boost: float = 1.0
    boost_level: float = 1.0e-3
    boost_time_s: float = 0.5
    #: per-actuator 2 × 2 least-squares gain on (F̂_c,i, F̂_v,i) (docs/paper/friction.md):
    #: dθ̂_i/dt = −g_i G^½ Q_i G^½ φ_i z_i, G = diag(γ_c, γ_v), φ_i = (sgn_ε(v_i), v_i),
    #: dQ_i/dt = −κ Q_i φ̄_i φ̄_iᵀ Q_i / (1 + ν φ̄_iᵀ Q_i φ̄_i) + λ Q_i, φ̄_i = G^½ φ_i, its
    #: eigenvalues clipped into [``ls_floor``, ``ls_ceiling``]; Q_i(0) = ``ls_initial`` I.
    #: κ = ``ls_rate`` (0: off, the gradient law), ν = ``ls_norm``, λ = ``ls_forget_per_s``
    ls_rate: float = 0.0
    ls_norm: float = 0.0
    ls_forget_per_s: float = 0.0
    ls_floor: float = 0.1
    ls_ceiling: float = 1.0
    ls_initial: float = 1.0

    def __post_init__(self) -> None:
        size = 3 * self.m + self.n
        for key in ("theta0", "lo", "hi", "gain"):
            val = getattr(self, key)
            if len(val) != size:
                raise ValueError(f"friction.{key} has {len(val)} entries; needs {size} "
                                 f"(3 × {self.m} actuators + {self.n} axes)")
            if not all(math.isfinite(v) for v in val):
                raise ValueError(f"friction.{key}={list(val)} must be finite")
        if any(g < 0.0 for g in self.gain):
            raise ValueError(f"friction gains {list(self.gain)} must be >= 0")
        if any(a > b for a, b in zip(self.lo, self.hi, strict=True)):
            raise ValueError("friction box: lower bound above upper bound")
        if not (self.width > 0.0 and self.static_width > 0.0):
            raise ValueError(f"friction widths {self.width!r}, {self.static_width!r} must be > 0")
        if not (self.gradient_filter_s >= 0.0 and self.boost >= 1.0
                and self.boost_level > 0.0 and self.boost_time_s > 0.0):
            raise ValueError(f"friction gradient_filter_s={self.gradient_filter_s!r} must be "
                             f">= 0, boost={self.boost!r} >= 1, boost_level="
                             f"{self.boost_level!r} and boost_time_s={self.boost_time_s!r} > 0")
        for key in ("ls_rate", "ls_norm", "ls_forget_per_s"):
            if not getattr(self, key) >= 0.0:
                raise ValueError(f"friction.{key}={getattr(self, key)!r} must be >= 0")
        if not 0.0 < self.ls_floor <= self.ls_initial <= self.ls_ceiling:
            raise ValueError(f"friction.ls_initial={self.ls_initial!r} must lie in [ls_floor, "
                             f"ls_ceiling] = [{self.ls_floor!r}, {self.ls_ceiling!r}], with "
                             f"ls_floor > 0")
        if self.rate not in RATES:
            raise ValueError(f"friction.rate={self.rate!r} unknown; allowed: {', '.join(RATES)}")

    @property
    def any_actuator(self) -> bool:
        return self.drive or self.inertia

    @property
    def active(self) -> bool:
        """True when any term is on (else the law is the one without friction terms)."""
        return self.drive or self.inertia or self.static

    def names(self, axes: tuple[str, ...]) -> tuple[str, ...]:
        """Each estimate's name: ``coulomb_1`` … (actuators numbered from 1), ``static_x``."""
        out = [f"{b}_{i + 1}" for b in BLOCKS[:3] for i in range(self.m)]
        return (*out, *(f"static_{a}" for a in axes))

    def mask(self) -> np.ndarray:
        """1 where the estimate's block is on, 0 where it is off."""
        m, n = self.m, self.n
        return np.array([float(self.drive)] * (2 * m) + [float(self.inertia)] * m
                        + [float(self.static)] * n)


def sgn(v: np.ndarray, width: float) -> np.ndarray:
    """The smoothed sign tanh(v/ε)."""
    return np.tanh(np.asarray(v, dtype=float) / width)


def actuator_compensation(ft: FrictionTerms, theta: np.ndarray, v: np.ndarray,
                          vdot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Y_a θ̂_a, Y_a as its three diagonals stacked (3, m)) at rates v, v̇."""
    m = ft.m
    rows = np.zeros((3, m))
    if ft.drive:
        rows[0] = sgn(v, ft.width)
        rows[1] = v
    if ft.inertia:
        rows[2] = vdot
    th = np.asarray(theta[:3 * m], dtype=float).reshape(3, m)
    return np.sum(rows * th, axis=0), rows


def static_regressor(ft: FrictionTerms, xdot: np.ndarray) -> np.ndarray:
    """The diagonal of Y_s = diag sgn_ε(Ẋ) (zeros when the static term is off)."""
    if not ft.static:
        return np.zeros(ft.n)
    return sgn(xdot, ft.static_width)


def ls_on(ft: FrictionTerms) -> bool:
    """Whether the least-squares gain is on (a rate > 0 and the drive terms on)."""
    return ft.ls_rate > 0.0 and ft.drive


def aux_size(ft: FrictionTerms) -> int:
    """Length of the adaptation's own state: the filtered Ĵ s (m) and its mean square (m);
    with the least-squares gain each actuator's Q_i (3 m: q11, q12, q22)."""
    base = ft.gradient_filter_s > 0.0 or ft.boost > 1.0 or ls_on(ft)
    if not base:
        return 0
    return 2 * ft.m + (3 * ft.m if ls_on(ft) else 0)


def gradient_signal(ft: FrictionTerms, aux: tuple[float, ...], dt: float, js: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, tuple[float, ...]]:
    """(the Ĵ s the adaptation uses, each actuator's gain multiplier (m), the new state).

    The low-pass z = Ĵ s / (1 + τ p), τ = ``gradient_filter_s``, averages the camera's
    frame-to-frame noise in ν over τ instead of letting one noisy sample at each velocity
    reversal step the estimates; the error schedule multiplies the actuator blocks'
    gains by 1 + (boost − 1) r²/(r² + δ⁴), r the mean square of z over ``boost_time_s``,
    so they learn fast while the error is large (the first seconds) and at the base gain
    once it is at the noise's level. Both off: Ĵ s itself, multipliers 1, no state. While
    the law holds its adaptation (a saturation hold, the conditioning guard) this is not
    called: the filter, the mean square and Q keep their values and go on from them."""
    m = ft.m
    js = np.asarray(js, dtype=float)
    size = aux_size(ft)
    if size == 0:
        return js, np.ones(m), ()
    a = np.asarray(aux, dtype=float) if len(aux) == size else initial_aux(ft)
    z, r, rest = a[:m], a[m:2 * m], a[2 * m:]
    z = z + min(1.0, dt / ft.gradient_filter_s) * (js - z) if ft.gradient_filter_s > 0.0 else js
    r = r + min(1.0, dt / ft.boost_time_s) * (z * z - r)
    mult = np.ones(m)
    if ft.boost > 1.0:
        mult = 1.0 + (ft.boost - 1.0) * r * r / (r * r + ft.boost_level ** 4)
    return z, mult, tuple(float(v) for v in np.concatenate([z, r, rest]))


def initial_aux(ft: FrictionTerms) -> np.ndarray:
    """The adaptation's initial own state (:func:`aux_size`)."""
    m = ft.m
    out = [np.zeros(2 * m)]
    if ls_on(ft):
        q = np.zeros((3, m))
        q[0] = q[2] = ft.ls_initial
        out.append(q.T.ravel())
    return np.concatenate(out)


def ls_gain(ft: FrictionTerms, aux: tuple[float, ...], dt: float, rows: np.ndarray
            ) -> tuple[np.ndarray | None, tuple[float, ...]]:
    """(each actuator's 2 × 2 gain G^½ Q_i G^½ on (F̂_c,i, F̂_v,i), shape (m, 2, 2), or None
    when the least-squares gain is off; the adaptation's new own state).

    Q_i, normalised to the base gains G = diag(γ_c, γ_v) (Q_i = I is the gradient law),
    shrinks along each actuator's excited direction φ̄_i = G^½ (sgn_ε(v_i), v_i):
    dQ/dt = −κ Q φ̄ φ̄ᵀ Q / (1 + ν φ̄ᵀ Q φ̄) + λ Q, then its eigenvalues are clipped into
    [floor, ceiling] (an Euler step at dt, as the rest of the law)."""
    if not ls_on(ft):
        return None, aux
    m = ft.m
    a = np.array(aux, dtype=float) if len(aux) == aux_size(ft) else initial_aux(ft)
    q = a[2 * m:5 * m].reshape(m, 3)
    # each Q_i = [[q11, q12], [q12, q22]], worked on its three entries (m at once): the
    # 2 x 2 algebra written out costs a fraction of batched matrix products on 3-8 blocks
    q11, q12, q22 = q[:, 0], q[:, 1], q[:, 2]
    g_c, g_v = math.sqrt(ft.gain[0]), math.sqrt(ft.gain[m])  # G^½ (one per block)
    p0, p1 = rows[0] * g_c, rows[1] * g_v                      # φ̄_i
    qp0, qp1 = q11 * p0 + q12 * p1, q12 * p0 + q22 * p1        # Q φ̄
    k = ft.ls_rate / (1.0 + ft.ls_norm * (p0 * qp0 + p1 * qp1))
    lam = ft.ls_forget_per_s
    q11 = q11 + dt * (lam * q11 - k * qp0 * qp0)
    q12 = q12 + dt * (lam * q12 - k * qp0 * qp1)
    q22 = q22 + dt * (lam * q22 - k * qp1 * qp1)
    clipped = np.array([clip_eigenvalues2(*qi, ft.ls_floor, ft.ls_ceiling)  # (m, 3)
                        for qi in zip(q11.tolist(), q12.tolist(), q22.tolist(), strict=True)])
    q11, q12, q22 = clipped[:, 0], clipped[:, 1], clipped[:, 2]
    a[2 * m:5 * m] = clipped.ravel()
    gain = np.empty((m, 2, 2))
    gain[:, 0, 0] = q11 * (g_c * g_c)
    gain[:, 0, 1] = gain[:, 1, 0] = q12 * (g_c * g_v)
    gain[:, 1, 1] = q22 * (g_v * g_v)
    return gain, tuple(a.tolist())


def clip_eigenvalues2(q11: float, q12: float, q22: float, lo: float, hi: float
                      ) -> tuple[float, float, float]:
    """A symmetric 2 × 2 matrix [[q11, q12], [q12, q22]] with its eigenvalues clipped into
    [lo, hi], its eigenvectors kept: Q' = w₁' I + (w₂' − w₁') P₂, P₂ = (Q − w₁ I)/(w₂ − w₁)
    the projector on the larger eigenvalue's eigenvector (Q' = clip(w) I when w₁ = w₂).
    On scalars: :func:`ls_gain` calls it per actuator, as does the 1 kHz step of
    :class:`control.laws.Theorem1FastFriction`."""
    mean = 0.5 * (q11 + q22)
    half = math.hypot(0.5 * (q11 - q22), q12)
    w1, w2 = mean - half, mean + half
    if w1 >= lo and w2 <= hi:
        return q11, q12, q22
    c1 = lo if w1 < lo else hi if w1 > hi else w1
    c2 = lo if w2 < lo else hi if w2 > hi else w2
    if not half > 0.0:
        return c1, 0.0, c1
    f = (c2 - c1) / (2.0 * half)
    return c1 + f * (q11 - w1), f * q12, c1 + f * (q22 - w1)


def adapt(ft: FrictionTerms, theta: np.ndarray, dt: float, rows: np.ndarray,
          ys: np.ndarray, js: np.ndarray, s: np.ndarray, sigma: float = 0.0,
          nominal: np.ndarray | None = None,
          mult: np.ndarray | None = None,
          ls: np.ndarray | None = None) -> tuple[float, ...]:
    """One projected step of dθ̂_a/dt = −Γ_a Y_aᵀ (Ĵ s), dθ̂_s/dt = −Γ_s Y_sᵀ s.

    Args:
        rows: Y_a's diagonals (3, m) from :func:`actuator_compensation`.
        ys: Y_s's diagonal (n).
        js: Ĵ s (m): the tracking variable mapped to the actuators.
        s: the tracking variable (n).
        sigma, nominal: the σ-modification's leak toward the nominal values.
        mult: each actuator's gain multiplier (:func:`gradient_signal`; None: 1).
        ls: each actuator's 2 × 2 gain on its Coulomb and viscous estimates
            (:func:`ls_gain`; None: the diagonal ``gain``).
    """
    th = np.asarray(theta, dtype=float)
    grad = np.concatenate([(rows * js[None, :]).ravel(), ys * s])
    gain = np.asarray(ft.gain, dtype=float)
    if mult is not None:  # each actuator's multiplier on its three blocks
        gain = gain * np.concatenate([np.tile(np.asarray(mult, dtype=float), 3),
                                      np.ones(ft.n)])
    step = gain * grad
    if ls is not None:  # the drive blocks take the 2 × 2 gain instead of the diagonal one
        m = ft.m
        g2 = np.stack([rows[0] * js, rows[1] * js], axis=1)         # (m, 2)
        d2 = np.einsum("mij,mj->mi", ls, g2)
        if mult is not None:
            d2 = d2 * np.asarray(mult, dtype=float)[:, None]
        step[:m], step[m:2 * m] = d2[:, 0], d2[:, 1]
    new = th - dt * step * ft.mask()
    if sigma > 0.0 and nominal is not None:
        new = new - dt * sigma * (th - nominal) * ft.mask()
    new = np.clip(new, ft.lo, ft.hi)
    return tuple(float(v) for v in new)
