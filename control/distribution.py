"""Tension distribution for any redundancy r = m − n ≥ 1.

Problem: given Jᵀ = A (n × m, full row rank) and a wrench w, find tensions u with
A u = w and lo ≤ u ≤ hi, and say when none exist. Among the feasible ones we take the
one closest to a preferred level u_p = lo + level·(hi − lo) (``level`` = μ2/(μ1 + μ2)
of Remark 4's weights: near lo for μ1 ≫ μ2, small internal force):

    minimise ‖u − u_p‖²  subject to  A u = w,  lo ≤ u ≤ hi.                 (QP)

Method (:func:`distribute_wrench`), exact for every r:

1. The closed-form solution u* = u_p + Aᵀ(AAᵀ)⁻¹(w − A u_p) — Pott's closed-form method
   with u_p for the middle — is the QP's optimum whenever it is inside the box; one
   n × n solve, the usual case inside the workspace.
2. Otherwise write u = u* + N λ (N an orthonormal basis of ker A, from an SVD); since
   u* − u_p ⊥ ker A the QP becomes the projection of λ = 0 onto the polytope
   {λ : lo ≤ u* + N λ ≤ hi} in R^r. Its optimum is the minimum-norm point of the affine
   set where some ≤ r independent constraints are active (KKT + Carathéodory), so
   enumerating those sets (2m + C(2m, 2) + … candidates, vectorised) and keeping the
   feasible candidate of least norm gives the exact optimum; no feasible candidate
   means the polytope is empty: infeasible.
   The enumeration's size, Σ_{s ≤ r} C(2m, s), grows combinatorially with the
   redundancy, so it is used only up to :data:`MAX_CANDIDATES` active sets (every
   shipped robot: at most a few hundred).
2'. Above that (many cables: a 20- or 100-cable planar robot), :func:`dual_newton`
   solves the same QP through its dual in R^n: u(ν) = clip(u_p + Aᵀν, lo, hi) is the
   box-constrained minimiser of the Lagrangian, and the concave dual φ(ν) has gradient
   w − A u(ν); a semismooth Newton method (Hessian −A D Aᵀ with D the free cables,
   backtracking on φ) drives the gradient to zero. Memory O(m n), time per iteration
   O(m n² + n³), at most :data:`NEWTON_ITERATIONS` iterations. Same optimum (the QP is
   strictly convex) when feasible; an unbounded dual (the iterate's norm beyond
   :data:`NEWTON_DIVERGED`, or no convergence) means infeasible.
3. Infeasible: the candidate with the smallest largest bound violation is returned,
   clipped into [lo, hi], with ``feasible=False`` (cables stay taut at ≥ lo; the wrench
   is then not met exactly). With the dual method, the last iterate's tensions u(ν)
   (inside [lo, hi] by construction) are returned instead.

The comparison with Pott's closed form plus its improved fallback (fix the worst cable
at its bound, redistribute the rest) and with scipy's QP/LP solvers — coverage of the
feasible set and time per call — is ``benchmarks/distribution.py``.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

#: tolerance on bounds and on the equality, N
TOL = 1e-9
#: most candidate active sets the exact enumeration handles (Σ_{s ≤ r} C(2m, s)); above
#: it :func:`dual_newton` is used. At this count one enumeration takes a few ms and a few
#: MB (a spatial 8-cable robot: 137; a planar xyth robot with 6 cables: 232)
MAX_CANDIDATES = 2_000
#: most Newton iterations of :func:`dual_newton` (each one n × n solve)
NEWTON_ITERATIONS = 200
#: a dual iterate this far out (relative to the problem's scale) is an unbounded dual
NEWTON_DIVERGED = 1e10


def candidate_count(m: int, n: int) -> int:
    """Σ_{s ≤ r} C(2m, s), r = m − n: the active sets the exact method enumerates."""
    from math import comb

    return sum(comb(2 * m, s) for s in range(m - n + 1))


def dual_newton(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                u_p: np.ndarray) -> tuple[np.ndarray, bool]:
    """(QP) through its dual (step 2' of the module docstring): (u, feasible)."""
    n, m = a.shape
    scale = max(1.0, float(np.max(np.abs(hi))), float(np.max(np.abs(w))))
    tol = TOL * scale

    def u_of(nu: np.ndarray) -> np.ndarray:
        return np.clip(u_p + a.T @ nu, lo, hi)

    def phi(nu: np.ndarray, u: np.ndarray) -> float:
        d = u - u_p
        return float(0.5 * d @ d - nu @ (a @ u - w))

    nu = np.linalg.lstsq(a @ a.T, w - a @ u_p, rcond=None)[0]  # the closed form's ν
    u = u_of(nu)
    f = phi(nu, u)
    reg = 1e-12 * float(np.trace(a @ a.T)) / n
    for _ in range(NEWTON_ITERATIONS):
        g = w - a @ u
        if float(np.max(np.abs(g))) <= tol:
            return u, True
        v = u_p + a.T @ nu
        free = (v > lo) & (v < hi)
        af = a[:, free]
        h = af @ af.T + reg * np.eye(n)
        try:
            d = np.linalg.solve(h, g)
        except np.linalg.LinAlgError:
            d = g
        t, slope = 1.0, float(g @ d)
        while True:
            cand = nu + t * d
            uc = u_of(cand)
            fc = phi(cand, uc)
            if fc >= f + 1e-4 * t * slope or t < 1e-12:
                break
            t *= 0.5
        if t < 1e-12 or float(np.linalg.norm(cand)) > NEWTON_DIVERGED * scale:
            break
        nu, u, f = cand, uc, fc
    return u, bool(float(np.max(np.abs(w - a @ u))) <= tol)


def closed_form(a: np.ndarray, w: np.ndarray, u_p: np.ndarray) -> np.ndarray:
    """u_p + Aᵀ(AAᵀ)⁻¹(w − A u_p): the solution of A u = w nearest u_p."""
    z = np.linalg.solve(a @ a.T, w - a @ u_p)
    return u_p + a.T @ z


def _candidates(g: np.ndarray, h: np.ndarray, r: int) -> np.ndarray:
    """Minimum-norm points of {λ : g_S λ = h_S} for every row set S, |S| ≤ r (rows
    linearly independent), stacked (k, r)."""
    out = [np.zeros((1, r))]
    rows = g.shape[0]
    # |S| = 1: λ = h_i g_i / |g_i|²
    nrm = np.einsum("ij,ij->i", g, g)
    ok = nrm > 1e-14
    out.append((h[ok] / nrm[ok])[:, None] * g[ok])
    for size in range(2, r + 1):
        idx = np.array(list(combinations(range(rows), size)), dtype=int)
        gs = g[idx]  # (k, size, r)
        hs = h[idx]  # (k, size)
        gram = gs @ np.transpose(gs, (0, 2, 1))
        det = np.linalg.det(gram)
        good = np.abs(det) > 1e-12 * np.maximum(1.0, np.prod(np.diagonal(gram, axis1=1, axis2=2),
                                                             axis=1))
        if not np.any(good):
            continue
        nu = np.linalg.solve(gram[good], hs[good][..., None])[..., 0]
        out.append(np.einsum("ksr,ks->kr", gs[good], nu))
    return np.concatenate(out, axis=0)


def distribute_wrench(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                      level: float = 0.5) -> tuple[np.ndarray, bool]:
    """Solve (QP) of the module docstring.

    Args:
        a: Jᵀ, shape (n, m), rank n, m > n.
        w: wrench, shape (n,).
        lo, hi: tension bounds per cable (m,) (N), lo < hi.
        level: preferred tension as a fraction of [lo, hi] (0 = lo, 1 = hi).

    Returns:
        (u, feasible): u meets A u = w and lo ≤ u ≤ hi (to 1e-9) when feasible;
        otherwise the least-violating tensions clipped into [lo, hi] and False.

    Raises:
        numpy.linalg.LinAlgError: A has rank < n (a singular pose).
    """
    a = np.asarray(a, dtype=float)
    w = np.asarray(w, dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    u_p = lo + level * (hi - lo)
    u0 = u_p + a.T @ np.linalg.solve(a @ a.T, w - a @ u_p)  # closed_form, inlined
    if (u0 - lo).min() >= -TOL and (hi - u0).min() >= -TOL:
        return u0, True
    n, m = a.shape
    r = m - n
    if candidate_count(m, n) > MAX_CANDIDATES:
        return dual_newton(a, w, lo, hi, u_p)
    vt = np.linalg.svd(a)[2]
    null = vt[n:].T  # (m, r), orthonormal
    g = np.vstack([null, -null])
    h = np.concatenate([hi - u0, u0 - lo])
    cand = _candidates(g, h, r)
    viol = np.max(cand @ g.T - h, axis=1)
    feas = viol <= TOL
    if np.any(feas):
        c = cand[feas]
        lam = c[np.argmin(np.einsum("ij,ij->i", c, c))]
        return np.clip(u0 + null @ lam, lo, hi), True
    lam = cand[np.argmin(viol)]
    return np.clip(u0 + null @ lam, lo, hi), False


def pott_improved(a: np.ndarray, w: np.ndarray, lo: np.ndarray,
                  hi: np.ndarray) -> tuple[np.ndarray, bool]:
    """Pott's closed-form method with the improved fallback (for the comparison only).

    u = u_m + A⁺(w − A u_m), u_m the middle of the box; while a cable is out of its
    bounds, the one furthest out is fixed at that bound, its share moved to the wrench,
    and the rest redistributed; fails when fewer than n + 1 cables remain free.
    """
    a = np.asarray(a, dtype=float)
    n, m = a.shape
    free = list(range(m))
    u = np.zeros(m)
    w_res = np.asarray(w, dtype=float).copy()
    mid = 0.5 * (lo + hi)
    while len(free) > n:
        af = a[:, free]
        uf = closed_form(af, w_res, mid[free])
        over = np.maximum(lo[free] - uf, uf - hi[free])
        k = int(np.argmax(over))
        if over[k] <= TOL:
            u[free] = uf
            return u, True
        i = free.pop(k)
        u[i] = lo[i] if uf[k] < lo[i] else hi[i]
        w_res = w_res - a[:, i] * u[i]
    return np.clip(u, lo, hi), False


def feasible_lp(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Ground truth for tests and the benchmark: does {A u = w, lo ≤ u ≤ hi} have a point?
    (scipy's HiGHS LP; scipy is a test/benchmark dependency only.)"""
    from scipy.optimize import linprog

    res = linprog(np.zeros(a.shape[1]), A_eq=a, b_eq=w, bounds=list(zip(lo, hi, strict=True)),
                  method="highs")
    return bool(res.status == 0)
