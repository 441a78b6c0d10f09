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

from functools import lru_cache
from itertools import combinations
from typing import Any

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


@lru_cache(maxsize=64)
def _row_sets(rows: int, size: int) -> np.ndarray:
    """Every set of ``size`` of ``rows`` constraint rows, (C(rows, size), size)."""
    out = np.array(list(combinations(range(rows), size)), dtype=int)
    out.flags.writeable = False  # shared by every caller
    return out


def _candidates_of_size(g: np.ndarray, h: np.ndarray, r: int, size: int) -> np.ndarray:
    """Minimum-norm points of {λ : g_S λ = h_S} for every row set S with |S| = size
    (rows linearly independent), stacked (k, r)."""
    if size == 0:
        return np.zeros((1, r))
    if size == 1:  # λ = h_i g_i / |g_i|²
        nrm = np.einsum("ij,ij->i", g, g)
        ok = nrm > 1e-14
        return (h[ok] / nrm[ok])[:, None] * g[ok]
    idx = _row_sets(g.shape[0], size)
    gs = g[idx]  # (k, size, r)
    hs = h[idx]  # (k, size)
    gram = gs @ np.transpose(gs, (0, 2, 1))
    det = np.linalg.det(gram)
    good = np.abs(det) > 1e-12 * np.maximum(1.0, np.prod(np.diagonal(gram, axis1=1, axis2=2),
                                                         axis=1))
    if not np.any(good):
        return np.zeros((0, r))
    nu = np.linalg.solve(gram[good], hs[good][..., None])[..., 0]
    return np.einsum("ksr,ks->kr", gs[good], nu)


def _candidates(g: np.ndarray, h: np.ndarray, r: int) -> np.ndarray:
    """Minimum-norm points of {λ : g_S λ = h_S} for every row set S, |S| ≤ r (rows
    linearly independent), stacked (k, r)."""
    return np.concatenate([_candidates_of_size(g, h, r, size) for size in range(r + 1)],
                          axis=0)


def _in_box(u: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Whether each effort vector (the last axis of ``u``) lies in [lo, hi] within TOL."""
    return ((u - lo).min(axis=-1) >= -TOL) & ((hi - u).min(axis=-1) >= -TOL)


def _closed_form_in_box(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                        level: float) -> tuple[Any, ...]:
    """(a, w, lo, hi as float arrays, u_p, the closed form u*, whether u* is in the box)."""
    a = np.asarray(a, dtype=float)
    w = np.asarray(w, dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    u_p = lo + level * (hi - lo)
    u0 = u_p + a.T @ np.linalg.solve(a @ a.T, w - a @ u_p)  # closed_form, inlined
    inside = bool(_in_box(u0, lo, hi))
    return a, w, lo, hi, u_p, u0, inside


def wrench_feasible(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                    level: float = 0.5) -> bool:
    """Whether (QP) is feasible: ``distribute_wrench(a, w, lo, hi, level)[1]``, sooner.

    The same candidates, enumerated by the number of active constraints and stopped at
    the first feasible one: any feasible candidate shows the polytope is not empty, and
    when it is not empty its optimum is a candidate, so the answer is exact. A
    trajectory's pre-run check asks only this, at every sample and for every parameter
    set; a candidate with one active bound usually settles it, without the C(2m, 2) + …
    sets the optimum needs.

    Raises:
        numpy.linalg.LinAlgError: A has rank < n (a singular pose).
    """
    a, w, lo, hi, u_p, u0, inside = _closed_form_in_box(a, w, lo, hi, level)
    if inside:
        return True
    n, m = a.shape
    if candidate_count(m, n) > MAX_CANDIDATES:
        return dual_newton(a, w, lo, hi, u_p)[1]
    r = m - n
    return _a_candidate_is_feasible(np.linalg.svd(a)[2][n:].T, u0, lo, hi, range(1, r + 1))


def _a_candidate_is_feasible(null: np.ndarray, u0: np.ndarray, lo: np.ndarray,
                             hi: np.ndarray, sizes: range) -> bool:
    """Whether a candidate with ``sizes`` active bounds is in the box: u = u* + N λ, N
    (m, r) an orthonormal basis of ker A, stopped at the first feasible one."""
    r = null.shape[1]
    g = np.vstack([null, -null])
    h = np.concatenate([hi - u0, u0 - lo])
    for size in sizes:
        cand = _candidates_of_size(g, h, r, size)
        if len(cand) and float(np.min(np.max(cand @ g.T - h, axis=1))) <= TOL:
            return True
    return False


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
    a, w, lo, hi, u_p, u0, inside = _closed_form_in_box(a, w, lo, hi, level)
    if inside:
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


def wrench_feasible_batch(a: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                          level: float = 0.5) -> np.ndarray:
    """:func:`wrench_feasible` of k problems at once: a (k, n, m), w (k, n) → (k,) bool.

    The closed form and the candidates with one active bound are computed for all k
    together, with the projector onto the null space, P = N Nᵀ (N orthonormal, from the
    SVD as :func:`distribute_wrench` takes it): the candidate that puts cable i at bound b
    is u* + (b − u*_i) P e_i / P_ii; then those with two (cables i and j at their bounds:
    u* + P[:, (i, j)] P_SS⁻¹ (b_S − u*_S)). Only a problem none of these settles goes on
    to :func:`wrench_feasible`'s enumeration of three and more active bounds (redundancy
    ≥ 3), on the null space and u* computed here.
    The pre-run check asks this for every parameter set at each sample of a trajectory
    (34 sets).

    Raises:
        numpy.linalg.LinAlgError: some A has rank < n (a singular pose).
    """
    a = np.asarray(a, dtype=float)
    w = np.asarray(w, dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    k, n, m = a.shape
    if candidate_count(m, n) > MAX_CANDIDATES:
        return np.array([wrench_feasible(a[j], w[j], lo, hi, level) for j in range(k)],
                        dtype=bool)
    u_p = lo + level * (hi - lo)
    at = np.transpose(a, (0, 2, 1))
    aat = a @ at
    z = np.linalg.solve(aat, (w - a @ u_p)[..., None])
    u0 = u_p + (at @ z)[..., 0]  # (k, m)
    ok = _in_box(u0, lo, hi)
    rest = np.flatnonzero(~ok)
    if len(rest) == 0:
        return ok
    ar, ur = a[rest], u0[rest]
    # P = N Nᵀ from an orthonormal null-space basis (the SVD, as distribute_wrench takes
    # it): I − Aᵀ(AAᵀ)⁻¹A leaves rounding of ~1e-16·cond(AAᵀ) where a cable is essential
    # (P_ii = 0), which a step (b − u*_i)/P_ii would blow up into a false candidate
    null = np.linalg.svd(ar)[2][:, n:, :]  # (k', r, m)
    proj = np.transpose(null, (0, 2, 1)) @ null
    diag = np.diagonal(proj, axis1=1, axis2=2)  # (k', m): |N_i|²
    usable = diag > 1e-14
    safe = np.where(usable, diag, 1.0)
    cols = np.transpose(proj, (0, 2, 1))  # (k', i, m): P e_i
    for bound in (hi, lo):
        step = (bound[None, :] - ur) / safe  # (k', m)
        cand = ur[:, None, :] + step[..., None] * cols  # (k', i, m): cable i at the bound
        inside = _in_box(cand, lo, hi)
        ok[rest] |= np.any(inside & usable, axis=1)
    if m - n < 2:
        return ok
    # two active bounds, cables i < j at bounds (b_i, b_j): u = u* + P[:, (i, j)] μ with
    # P_SS μ = b_S − u*_S (the same bound of one cable twice is a dependent pair)
    left = np.flatnonzero(~ok[rest])
    if len(left):
        sel = rest[left]
        pr, ul = proj[left], u0[sel]
        ii, jj = np.triu_indices(m, 1)
        pii, pjj, pij = pr[:, ii, ii], pr[:, jj, jj], pr[:, ii, jj]  # (k'', pairs)
        det = pii * pjj - pij * pij
        good = np.abs(det) > 1e-12 * np.maximum(1.0, pii * pjj)
        det = np.where(good, det, 1.0)
        ci, cj = np.transpose(pr[:, :, ii], (0, 2, 1)), np.transpose(pr[:, :, jj], (0, 2, 1))
        for bi in (hi, lo):
            for bj in (hi, lo):
                hi_ = bi[ii][None, :] - ul[:, ii]
                hj_ = bj[jj][None, :] - ul[:, jj]
                mi = (pjj * hi_ - pij * hj_) / det
                mj = (pii * hj_ - pij * hi_) / det
                cand = ul[:, None, :] + mi[..., None] * ci + mj[..., None] * cj
                inside = _in_box(cand, lo, hi)
                ok[sel] |= np.any(inside & good, axis=1)
    # three or more active bounds: the same enumeration, on this null space and u*, from
    # three (one and two were settled above)
    for p in np.flatnonzero(~ok[rest]) if m - n >= 3 else ():
        ok[rest[p]] = _a_candidate_is_feasible(null[p].T, ur[p], lo, hi, range(3, m - n + 1))
    return ok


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
