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
   redundancy; :func:`check_redundancy` refuses a robot whose count exceeds
   :data:`MAX_CANDIDATES` (so the memory of one call stays below about 100 MB), and
   :func:`distribute_wrench` refuses it too rather than allocating without bound.
3. Infeasible: the candidate with the smallest largest bound violation is returned,
   clipped into [lo, hi], with ``feasible=False`` (cables stay taut at ≥ lo; the wrench
   is then not met exactly).

The comparison with Pott's closed form plus its improved fallback (fix the worst cable
at its bound, redistribute the rest) and with scipy's QP/LP solvers — coverage of the
feasible set and time per call — is ``benchmarks/distribution.py``.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

#: tolerance on bounds and on the equality, N
TOL = 1e-9
#: most candidate active sets one call may enumerate (Σ_{s ≤ r} C(2m, s)); with r ≤ 9 at
#: this count the arrays of one call stay below about 100 MB (e.g. a planar xyth robot
#: with 10 cables: 137 980 candidates; 12 cables: 2.6e6, refused)
MAX_CANDIDATES = 300_000


def candidate_count(m: int, n: int) -> int:
    """Σ_{s ≤ r} C(2m, s), r = m − n: the active sets the exact method enumerates."""
    from math import comb

    return sum(comb(2 * m, s) for s in range(m - n + 1))


def check_redundancy(m: int, n: int) -> None:
    """Refuse (``ValueError``, naming the limit) a robot of ``m`` actuators and ``n`` task
    coordinates whose tension distribution would enumerate more than
    :data:`MAX_CANDIDATES` active sets."""
    k = candidate_count(m, n)
    if k > MAX_CANDIDATES:
        best = max(mm for mm in range(n + 1, m) if candidate_count(mm, n) <= MAX_CANDIDATES)
        raise ValueError(f"{m} actuators on n = {n} task coordinates (redundancy {m - n}): the "
                         f"exact tension distribution would enumerate {k:.3g} active sets, "
                         f"allowed at most {MAX_CANDIDATES}; use at most {best} actuators for "
                         f"n = {n}")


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
    check_redundancy(m, n)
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
