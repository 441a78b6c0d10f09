"""The described spatial robot's Theorem-1 step fused into one compiled call (numba).

:class:`control.described_step.DescribedTheorem1` runs the step as a few dozen small
numpy calls (~110–130 µs for the 8-cable example, most of it call overhead on 6 × 10 and
6 × 8 arrays). The functions here are the same arithmetic written as loops over flat
float arrays, so that numba can compile them into one call; without numba (or with
``PARADAPT_NO_NUMBA=1``) they are not used and the numpy step runs. Tests hold the
compiled step equal to the numpy one (and so to the generic :class:`control.laws.Theorem1`)
to 1e-9 in the tensions and 1e-12 in the estimates.

Scope (else the numpy step runs): platform kind ``xyz``, one cable per actuator (no
groups) in actuator order. The kernel covers the usual cycle — Ĵᵀ well conditioned and
the closed-form tensions (the first step of :func:`control.distribution.distribute_wrench`)
inside the limits. Any other cycle (the exact enumeration is needed, the conditioning
guard trips, a non-finite input, a non-positive length) returns a status and the caller
runs that cycle with the numpy step instead (rare along a feasible trajectory).

The condition number and the closed-form solve use one Jacobi eigen-decomposition of
Ĵᵀ Ĵ (6 × 6, symmetric): cond(Ĵᵀ) = sqrt(λ_max/λ_min). Squaring costs accuracy only
for cond ≳ 1e7, which :data:`control.guard.SINGULAR_CONDITION` already treats as singular.
The conditioning guard and the adaptation hold are :mod:`control.guard`'s functions,
compiled and called from the kernel.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from control.guard import adaptation_hold, condition_guard
from control.jit import LazyKernels, rebind

#: kernel status: the cycle is complete; the numpy code must finish it
DONE, FINISH_IN_NUMPY = 0, 1
#: layout of the float parameter vector ``prm``
P_DELTA, P_RHO, P_CA, P_CB, P_DT, P_LEVEL, P_MAXCOND, P_SIGMA, P_T, P_UNTIL, P_HOLD = range(11)
#: layout of the flag vector ``flg``
F_ADAPTIVE, F_FREEZE = range(2)
#: layout of the scalar outputs ``res``
R_STATUS, R_COND, R_NSAT, R_UNTIL = range(4)


def _k_jl_coeffs(th2: float, out: np.ndarray) -> None:
    """α, β, α'/θ, β'/θ of T(φ) (see :func:`control.robots.rigid_body._jl_coeffs`)."""
    if th2 < 1e-6:
        out[0] = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
        out[1] = 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0
        out[2] = -1.0 / 12.0 + th2 / 180.0
        out[3] = -1.0 / 60.0 + th2 / 1260.0
        return
    th = math.sqrt(th2)
    s, c = math.sin(th), math.cos(th)
    out[0] = (1.0 - c) / th2
    out[1] = (th - s) / (th2 * th)
    out[2] = (th * s - 2.0 * (1.0 - c)) / (th2 * th2)
    out[3] = ((1.0 - c) * th - 3.0 * (th - s)) / (th2 * th2 * th)


def _k_pose(phi0: float, phi1: float, phi2: float, v0: float, v1: float, v2: float,
            r0: np.ndarray, rot: np.ndarray, t: np.ndarray, td: np.ndarray,
            co: np.ndarray) -> None:
    """R = exp([φ]×) R₀, T(φ), Ṫ along φ̇ = v into ``rot``, ``t``, ``td`` (3 × 3); the
    formulas of :func:`control.robots.rigid_body.rotation_and_jacobians`."""
    th2 = phi0 * phi0 + phi1 * phi1 + phi2 * phi2
    _k_jl_coeffs(th2, co)
    a, b, da, db = co[0], co[1], co[2], co[3]
    if th2 < 1e-12:
        s_, c_ = 1.0, 0.5
    else:
        th = math.sqrt(th2)
        s_, c_ = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    p = (phi0, phi1, phi2)
    v = (v0, v1, v2)
    pv = phi0 * v0 + phi1 * v1 + phi2 * v2
    pp = th2
    ex = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            # [φ]×[φ]× = φφᵀ − |φ|² I ; [φ]×[v]× + [v]×[φ]× = φvᵀ + vφᵀ − 2(φ·v) I
            kk = p[i] * p[j]
            kvvk = p[i] * v[j] + v[i] * p[j]
            eye = 0.0
            if i == j:
                kk -= pp
                kvvk -= 2.0 * pv
                eye = 1.0
            k = 0.0
            kv = 0.0
            if i != j:
                # [x]×[i][j] = −ε_ijk x_k
                m = 3 - i - j
                sign = 1.0 if (j - i) % 3 == 1 else -1.0
                k = -sign * p[m]
                kv = -sign * v[m]
            ex[i, j] = eye + s_ * k + c_ * kk
            t[i, j] = eye + a * k + b * kk
            td[i, j] = da * pv * k + a * kv + db * pv * kk + b * kvvk
    for i in range(3):
        for j in range(3):
            rot[i, j] = ex[i, 0] * r0[0, j] + ex[i, 1] * r0[1, j] + ex[i, 2] * r0[2, j]


def _k_regressor(x: np.ndarray, xdot: np.ndarray, xi1: np.ndarray, xi2: np.ndarray,
                 g: np.ndarray, rot: np.ndarray, t: np.ndarray, td: np.ndarray,
                 y: np.ndarray) -> None:
    """Y_m (6 × 10) of :meth:`DescribedCableRobot._regressor_xyz` into ``y``."""
    w1 = np.empty(3)
    w2 = np.empty(3)
    al = np.empty(3)
    a = np.empty(3)
    for i in range(3):
        w1[i] = t[i, 0] * xdot[3] + t[i, 1] * xdot[4] + t[i, 2] * xdot[5]
        w2[i] = t[i, 0] * xi2[3] + t[i, 1] * xi2[4] + t[i, 2] * xi2[5]
        al[i] = (t[i, 0] * xi1[3] + t[i, 1] * xi1[4] + t[i, 2] * xi1[5]
                 + td[i, 0] * xi2[3] + td[i, 1] * xi2[4] + td[i, 2] * xi2[5])
        a[i] = xi1[i] - g[i]
    alb = np.empty(3)
    w1b = np.empty(3)
    w2b = np.empty(3)
    for k in range(3):
        alb[k] = rot[0, k] * al[0] + rot[1, k] * al[1] + rot[2, k] * al[2]
        w1b[k] = rot[0, k] * w1[0] + rot[1, k] * w1[1] + rot[2, k] * w1[2]
        w2b[k] = rot[0, k] * w2[0] + rot[1, k] * w2[1] + rot[2, k] * w2[2]
    d12 = w1[0] * w2[0] + w1[1] * w2[1] + w1[2] * w2[2]
    # force rows, first-moment columns: ([α]× + [ω1]×[ω2]×) R
    m1 = np.empty((3, 3))
    m1[0, 0], m1[0, 1], m1[0, 2] = 0.0, -al[2], al[1]
    m1[1, 0], m1[1, 1], m1[1, 2] = al[2], 0.0, -al[0]
    m1[2, 0], m1[2, 1], m1[2, 2] = -al[1], al[0], 0.0
    for i in range(3):
        for k in range(3):
            m1[i, k] += w2[i] * w1[k]
        m1[i, i] -= d12
    # −[a]× R, row i of [a]× R
    ha = np.empty((3, 3))
    for k in range(3):
        ha[0, k] = a[1] * rot[2, k] - a[2] * rot[1, k]
        ha[1, k] = a[2] * rot[0, k] - a[0] * rot[2, k]
        ha[2, k] = a[0] * rot[1, k] - a[1] * rot[0, k]
    # q = L(α_b) + [ω1_b]× L(ω2_b)  (3 × 6)
    lw = np.zeros((3, 6))
    lw[0, 0], lw[0, 3], lw[0, 4] = w2b[0], w2b[1], w2b[2]
    lw[1, 1], lw[1, 3], lw[1, 5] = w2b[1], w2b[0], w2b[2]
    lw[2, 2], lw[2, 4], lw[2, 5] = w2b[2], w2b[0], w2b[1]
    hw = np.zeros((3, 3))
    hw[0, 1], hw[0, 2] = -w1b[2], w1b[1]
    hw[1, 0], hw[1, 2] = w1b[2], -w1b[0]
    hw[2, 0], hw[2, 1] = -w1b[1], w1b[0]
    q = np.zeros((3, 6))
    q[0, 0], q[0, 3], q[0, 4] = alb[0], alb[1], alb[2]
    q[1, 1], q[1, 3], q[1, 5] = alb[1], alb[0], alb[2]
    q[2, 2], q[2, 4], q[2, 5] = alb[2], alb[0], alb[1]
    for i in range(3):
        for c in range(6):
            q[i, c] += hw[i, 0] * lw[0, c] + hw[i, 1] * lw[1, c] + hw[i, 2] * lw[2, c]
    # Tᵀ R
    tr = np.empty((3, 3))
    for i in range(3):
        for k in range(3):
            tr[i, k] = t[0, i] * rot[0, k] + t[1, i] * rot[1, k] + t[2, i] * rot[2, k]
    for i in range(3):
        y[i, 0] = a[i]
        for k in range(3):
            y[i, 1 + k] = m1[i, 0] * rot[0, k] + m1[i, 1] * rot[1, k] + m1[i, 2] * rot[2, k]
        for c in range(6):
            y[i, 4 + c] = 0.0
    for i in range(3):
        y[3 + i, 0] = 0.0
        for k in range(3):
            y[3 + i, 1 + k] = -(t[0, i] * ha[0, k] + t[1, i] * ha[1, k] + t[2, i] * ha[2, k])
        for c in range(6):
            y[3 + i, 4 + c] = tr[i, 0] * q[0, c] + tr[i, 1] * q[1, c] + tr[i, 2] * q[2, c]


def _k_forward(x: np.ndarray, xdot: np.ndarray, uc: np.ndarray, anc: np.ndarray,
               b: np.ndarray, r0: np.ndarray, g: np.ndarray, dyn: np.ndarray,
               out: np.ndarray) -> int:
    """Ẍ of :meth:`DescribedCableRobot.forward_dynamics` (kind ``xyz``, no external
    wrench) into ``out``: the cables' generalised force, M⁻¹ of it less
    Y_m(0, Ẋ, Ẋ) θ_m, M solved by Gaussian elimination with partial pivoting. Returns
    0, or 1 when a cable has zero length or M is singular (the caller then runs the
    numpy path, which raises or returns what it does)."""
    rot = np.empty((3, 3))
    t = np.empty((3, 3))
    td = np.empty((3, 3))
    co = np.empty(4)
    _k_pose(x[3], x[4], x[5], xdot[3], xdot[4], xdot[5], r0, rot, t, td, co)
    f = np.zeros(3)
    tau = np.zeros(3)
    for c in range(anc.shape[0]):
        r0_ = rot[0, 0] * b[c, 0] + rot[0, 1] * b[c, 1] + rot[0, 2] * b[c, 2]
        r1_ = rot[1, 0] * b[c, 0] + rot[1, 1] * b[c, 1] + rot[1, 2] * b[c, 2]
        r2_ = rot[2, 0] * b[c, 0] + rot[2, 1] * b[c, 1] + rot[2, 2] * b[c, 2]
        v0 = anc[c, 0] - x[0] - r0_
        v1 = anc[c, 1] - x[1] - r1_
        v2 = anc[c, 2] - x[2] - r2_
        n = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if not n > 0.0:
            return 1
        u = uc[c] / n
        f[0] += u * v0
        f[1] += u * v1
        f[2] += u * v2
        tau[0] += u * (r1_ * v2 - r2_ * v1)
        tau[1] += u * (r2_ * v0 - r0_ * v2)
        tau[2] += u * (r0_ * v1 - r1_ * v0)
    y = np.empty((6, 10))
    zero = np.zeros(6)
    _k_regressor(x, xdot, zero, xdot, g, rot, t, td, y)
    rhs = np.empty(6)
    for i in range(3):
        rhs[i] = f[i]
        rhs[3 + i] = t[0, i] * tau[0] + t[1, i] * tau[1] + t[2, i] * tau[2]
    for i in range(6):
        acc = 0.0
        for k in range(10):
            acc += y[i, k] * dyn[k]
        rhs[i] -= acc
    # M = [[m I, −[h_w]× T], [Tᵀ [h_w]×, Tᵀ R I_b Rᵀ T]], h_w = R h
    mass = dyn[0]
    hw = np.empty(3)
    for i in range(3):
        hw[i] = rot[i, 0] * dyn[1] + rot[i, 1] * dyn[2] + rot[i, 2] * dyn[3]
    hh = np.zeros((3, 3))
    hh[0, 1], hh[0, 2] = -hw[2], hw[1]
    hh[1, 0], hh[1, 2] = hw[2], -hw[0]
    hh[2, 0], hh[2, 1] = -hw[1], hw[0]
    ib = np.empty((3, 3))
    ib[0, 0], ib[1, 1], ib[2, 2] = dyn[4], dyn[5], dyn[6]
    ib[0, 1] = ib[1, 0] = dyn[7]
    ib[0, 2] = ib[2, 0] = dyn[8]
    ib[1, 2] = ib[2, 1] = dyn[9]
    iw = rot @ ib @ rot.T
    m = np.zeros((6, 6))
    ht = hh @ t
    tit = t.T @ iw @ t
    for i in range(3):
        m[i, i] = mass
        for j in range(3):
            m[i, 3 + j] = -ht[i, j]
            m[3 + j, i] = -ht[i, j]  # Tᵀ [h_w]× = −([h_w]× T)ᵀ
            m[3 + i, 3 + j] = tit[i, j]
    for col in range(6):
        piv = col
        for r in range(col + 1, 6):
            if abs(m[r, col]) > abs(m[piv, col]):
                piv = r
        if not abs(m[piv, col]) > 0.0:
            return 1
        if piv != col:
            for k in range(6):
                m[col, k], m[piv, k] = m[piv, k], m[col, k]
            rhs[col], rhs[piv] = rhs[piv], rhs[col]
        for r in range(col + 1, 6):
            fct = m[r, col] / m[col, col]
            for k in range(col, 6):
                m[r, k] -= fct * m[col, k]
            rhs[r] -= fct * rhs[col]
    for i in range(5, -1, -1):
        acc = rhs[i]
        for k in range(i + 1, 6):
            acc -= m[i, k] * out[k]
        out[i] = acc / m[i, i]
    return 0


def _k_jacobi(a: np.ndarray, v: np.ndarray) -> None:
    """Symmetric ``a`` (n × n) → diagonal (its eigenvalues) in place, ``v`` its
    eigenvectors (columns): cyclic Jacobi rotations until the off-diagonal part is
    below 1e-15² of the matrix's squared norm (a few sweeps for 6 × 6)."""
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            v[i, j] = 1.0 if i == j else 0.0
    tot = 0.0
    for i in range(n):
        for j in range(n):
            tot += a[i, j] * a[i, j]
    for _sweep in range(50):
        off = 0.0
        for p in range(n):
            for q in range(p + 1, n):
                off += a[p, q] * a[p, q]
        if off <= 1e-30 * tot:
            return
        for p in range(n):
            for q in range(p + 1, n):
                apq = a[p, q]
                if apq == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * apq)
                tt = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    tt = -tt
                c = 1.0 / math.sqrt(tt * tt + 1.0)
                s = tt * c
                for k in range(n):  # A ← A J
                    akp, akq = a[k, p], a[k, q]
                    a[k, p] = c * akp - s * akq
                    a[k, q] = s * akp + c * akq
                for k in range(n):  # A ← Jᵀ A
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k] = c * apk - s * aqk
                    a[q, k] = s * apk + c * aqk
                a[p, q] = 0.0
                a[q, p] = 0.0
                for k in range(n):  # V ← V J
                    vkp, vkq = v[k, p], v[k, q]
                    v[k, p] = c * vkp - s * vkq
                    v[k, q] = s * vkp + c * vkq


def _k_step(x: np.ndarray, q: np.ndarray, rx: np.ndarray, rxd: np.ndarray, rxdd: np.ndarray,
            qc: np.ndarray, thk: np.ndarray, thm: np.ndarray, a_const: np.ndarray,
            occ: np.ndarray, bb: np.ndarray, r0: np.ndarray, grav: np.ndarray,
            k1: np.ndarray, k2: np.ndarray, gm: np.ndarray, gk: np.ndarray,
            box: np.ndarray, boxk: np.ndarray, nom_m: np.ndarray, nom_k: np.ndarray,
            lims: np.ndarray, prm: np.ndarray, flg: np.ndarray,
            jt: np.ndarray, ym: np.ndarray, w: np.ndarray, u: np.ndarray, nu: np.ndarray,
            qc_new: np.ndarray, thk_new: np.ndarray, thm_new: np.ndarray, res: np.ndarray) -> None:
    """One :class:`control.described_step.DescribedTheorem1` step (module docstring).

    ``occ`` rows (parameter k, cable i, coordinate c); ``box`` rows (lo, hi) of θ_m and
    ``boxk`` of θ_k; ``lims`` rows (distribution lo, distribution hi, saturation lo,
    saturation hi) per cable. Outputs: Ĵᵀ, Y_m, w, u, ν, the observer state, the new
    estimates, ``res`` (status, cond, nsat, hold end). With status FINISH_IN_NUMPY only
    ν and the observer state are final.
    """
    mc = bb.shape[0]
    delta, rho = prm[P_DELTA], prm[P_RHO]
    dt = prm[P_DT]
    res[R_STATUS] = FINISH_IN_NUMPY
    res[R_NSAT] = 0.0
    res[R_UNTIL] = prm[P_UNTIL]
    res[R_COND] = math.inf
    e = np.empty(6)
    for i in range(6):
        e[i] = x[i] - rx[i]
        nu[i] = qc[i] + delta * e[i]
        qc_new[i] = prm[P_CA] * qc[i] + prm[P_CB] * e[i]
    for i in range(mc):
        if not q[i] > 0.0:
            return  # the numpy code raises naming the lengths
    # estimated anchors
    ah = a_const.copy()
    for r in range(occ.shape[0]):
        ah[occ[r, 1], occ[r, 2]] = thk[occ[r, 0]]
    rot = np.empty((3, 3))
    tm = np.empty((3, 3))
    td = np.empty((3, 3))
    co = np.empty(4)
    _k_pose(x[3], x[4], x[5], rxd[3], rxd[4], rxd[5], r0, rot, tm, td, co)
    # Ĵᵀ columns: [(â − p − R b)/l ; Tᵀ (R b × (â − p))/l]
    rb = np.empty((mc, 3))
    for i in range(mc):
        inv = 1.0 / q[i]
        for c in range(3):
            rb[i, c] = rot[c, 0] * bb[i, 0] + rot[c, 1] * bb[i, 1] + rot[c, 2] * bb[i, 2]
        ap0, ap1, ap2 = ah[i, 0] - x[0], ah[i, 1] - x[1], ah[i, 2] - x[2]
        jt[0, i] = (ap0 - rb[i, 0]) * inv
        jt[1, i] = (ap1 - rb[i, 1]) * inv
        jt[2, i] = (ap2 - rb[i, 2]) * inv
        m0 = (rb[i, 1] * ap2 - rb[i, 2] * ap1) * inv
        m1 = (rb[i, 2] * ap0 - rb[i, 0] * ap2) * inv
        m2 = (rb[i, 0] * ap1 - rb[i, 1] * ap0) * inv
        for k in range(3):
            jt[3 + k, i] = tm[0, k] * m0 + tm[1, k] * m1 + tm[2, k] * m2
    _k_regressor(x, rxd, rxdd, rxd, grav, rot, tm, td, ym)
    npar = thm.shape[0]
    finite = True
    for i in range(6):
        acc = 0.0
        for j in range(npar):
            acc += ym[i, j] * thm[j]
        w[i] = acc - k1[i] * nu[i] - k2[i] * e[i]
        if not math.isfinite(w[i]):
            finite = False
        for j in range(mc):
            if not math.isfinite(jt[i, j]):
                finite = False
    if not finite:
        return
    # G = Ĵᵀ Ĵ ; eigen-decomposition for the condition number and the solve
    gg = np.empty((6, 6))
    for i in range(6):
        for j in range(i, 6):
            acc = 0.0
            for k in range(mc):
                acc += jt[i, k] * jt[j, k]
            gg[i, j] = acc
            gg[j, i] = acc
    vv = np.empty((6, 6))
    _k_jacobi(gg, vv)
    lmin, lmax = gg[0, 0], gg[0, 0]
    for i in range(1, 6):
        lmin = min(lmin, gg[i, i])
        lmax = max(lmax, gg[i, i])
    cond, invert = condition_guard(math.sqrt(lmax / lmin) if lmin > 0.0 else math.inf,
                                   prm[P_MAXCOND])
    res[R_COND] = cond
    if not invert:
        return  # the numpy step finishes the guarded cycle (the same guard)
    # closed form: u = u_p + Ĵ G⁻¹ (w − Ĵᵀ u_p)
    level = prm[P_LEVEL]
    up = np.empty(mc)
    for j in range(mc):
        up[j] = lims[0, j] + level * (lims[1, j] - lims[0, j])
    rr = np.empty(6)
    for i in range(6):
        acc = w[i]
        for j in range(mc):
            acc -= jt[i, j] * up[j]
        rr[i] = acc
    z = np.zeros(6)
    for k in range(6):
        acc = 0.0
        for i in range(6):
            acc += vv[i, k] * rr[i]
        acc /= gg[k, k]
        for i in range(6):
            z[i] += vv[i, k] * acc
    for j in range(mc):
        acc = up[j]
        for i in range(6):
            acc += jt[i, j] * z[i]
        if acc - lims[0, j] < -1e-9 or lims[1, j] - acc < -1e-9:  # distribution.TOL
            return
        u[j] = acc
    # saturation (control.tension.saturate)
    nsat = 0
    for j in range(mc):
        if not u[j] >= lims[2, j]:
            u[j] = lims[2, j]
            nsat += 1
        elif u[j] > lims[3, j]:
            u[j] = lims[3, j]
            nsat += 1
    res[R_NSAT] = nsat
    hold, until = adaptation_hold(prm[P_T], nsat > 0, prm[P_UNTIL], flg[F_FREEZE] != 0,
                                  prm[P_HOLD])
    res[R_UNTIL] = until
    for j in range(npar):
        thm_new[j] = thm[j]
    for j in range(thk.shape[0]):
        thk_new[j] = thk[j]
    if flg[F_ADAPTIVE] and not hold:
        sigma = prm[P_SIGMA]
        s = np.empty(6)
        for i in range(6):
            s[i] = nu[i] + rho * math.tanh(e[i])
        for j in range(npar):
            acc = 0.0
            for i in range(6):
                acc += ym[i, j] * s[i]
            v = thm[j] - dt * gm[j] * acc
            if sigma > 0.0:
                v = v - dt * sigma * (thm[j] - nom_m[j])
            thm_new[j] = min(max(v, box[0, j]), box[1, j])
        # (T s_r) and, per cable, (u_i/l_i)(s_p + (T s_r) × R b_i)
        hs0 = tm[0, 0] * s[3] + tm[0, 1] * s[4] + tm[0, 2] * s[5]
        hs1 = tm[1, 0] * s[3] + tm[1, 1] * s[4] + tm[1, 2] * s[5]
        hs2 = tm[2, 0] * s[3] + tm[2, 1] * s[4] + tm[2, 2] * s[5]
        gv = np.empty((mc, 3))
        for i in range(mc):
            uc = u[i] / q[i]
            gv[i, 0] = (s[0] + (hs1 * rb[i, 2] - hs2 * rb[i, 1])) * uc
            gv[i, 1] = (s[1] + (hs2 * rb[i, 0] - hs0 * rb[i, 2])) * uc
            gv[i, 2] = (s[2] + (hs0 * rb[i, 1] - hs1 * rb[i, 0])) * uc
        grad = np.zeros(thk.shape[0])
        for r in range(occ.shape[0]):
            grad[occ[r, 0]] += gv[occ[r, 1], occ[r, 2]]
        for k in range(thk.shape[0]):
            v = thk[k] + dt * gk[k] * grad[k]
            if sigma > 0.0:
                v = v - dt * sigma * (thk[k] - nom_k[k])
            thk_new[k] = min(max(v, boxk[0, k]), boxk[1, k])
    res[R_STATUS] = DONE


def _build_kernels(jit: Any) -> dict[str, Callable[..., Any]]:
    g: dict[str, Any] = {"_k_jl_coeffs": jit(_k_jl_coeffs),
                         "condition_guard": jit(condition_guard),
                         "adaptation_hold": jit(adaptation_hold)}
    g["_k_pose"] = jit(rebind(_k_pose, g))
    g["_k_regressor"] = jit(_k_regressor)
    g["_k_jacobi"] = jit(_k_jacobi)
    g["_k_step"] = jit(rebind(_k_step, g))
    g["_k_forward"] = jit(rebind(_k_forward, g))
    return {"step": g["_k_step"], "regressor": g["_k_regressor"], "pose": g["_k_pose"],
            "jacobi": g["_k_jacobi"], "forward": g["_k_forward"]}


_KERNELS = LazyKernels(_build_kernels)


def use_compiled(enabled: bool) -> bool:
    """Switch the compiled step on or off for laws built from now on (the benchmark
    and the agreement tests compare both in one process); returns the previous setting."""
    return bool(_KERNELS.use(enabled))


def compiled_kernels() -> dict[str, Callable[..., Any]] | None:
    """The compiled kernels (``step``, ``regressor``, ``pose``, ``jacobi``, ``forward``: the
    plant's forward dynamics), or None without
    numba, with ``PARADAPT_NO_NUMBA=1`` or after ``use_compiled(False)``. Compiled on first
    use and cached on disk by numba (``cache=True``)."""
    kernels: dict[str, Callable[..., Any]] | None = _KERNELS.get()
    return kernels
