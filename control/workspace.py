"""Wrench-feasible workspace of a cable robot (pure math).

A pose X is *wrench-feasible* for the parameters θ = (θ_k, θ_m) when, at rest, the
platform can be held — and accelerated by ±a_margin along every task axis — against
gravity and a given external wrench with every tension in [lo, hi]: for every required
generalised force w = M(X) a + G(X) − w_ext, a ∈ {0, ±a_margin e_i}, some u in the box
has Jᵀ(X; θ_k) u = w (:func:`control.distribution.wrench_feasible`, exact).

Along a trajectory the required force is the desired motion's inverse dynamics
Y_m(Ẍ_d, Ẋ_d, X_d) θ_m − w_ext; :func:`first_infeasible` checks it for several parameter
sets (the nominal model and corners of the uncertainty box) and names the first sample
that fails.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from control.distribution import wrench_feasible, wrench_feasible_batch
from control.robots.base import ParameterSet


def required_wrenches(robot, x: np.ndarray, dyn: np.ndarray, w_ext: np.ndarray,  # noqa: ANN001
                      acc_margin: float | Sequence[float]) -> np.ndarray:
    """The generalised forces (k, n) the cables must supply at rest at x."""
    n = robot.n
    zero = np.zeros(n)
    g = robot.dyn_regressor(x, zero, zero, zero) @ dyn - w_ext
    margin = np.broadcast_to(np.asarray(acc_margin, dtype=float), (n,))
    out = [g]
    if np.any(margin > 0):
        mm = robot.mass_matrix(x, dyn)
        for i in range(n):
            if margin[i] > 0:
                out.append(g + mm[:, i] * margin[i])
                out.append(g - mm[:, i] * margin[i])
    return np.asarray(out)


def pose_feasible(robot, x: np.ndarray, params: ParameterSet, lo: np.ndarray,  # noqa: ANN001
                  hi: np.ndarray, w_ext: np.ndarray | None = None,
                  acc_margin: float | Sequence[float] = 0.0) -> bool:
    """True when x is wrench-feasible for ``params`` (see the module docstring)."""
    x = np.asarray(x, dtype=float)
    wext = np.zeros(robot.n) if w_ext is None else np.asarray(w_ext, dtype=float)
    try:
        a = robot.wrench_matrix(x, params)
        for w in required_wrenches(robot, x, params.dyn, wext, acc_margin):
            if not wrench_feasible(a, w, lo, hi):
                return False
    except (ValueError, np.linalg.LinAlgError):
        return False
    return True


def box_corners(lo: np.ndarray, hi: np.ndarray, limit: int = 32,
                seed: int = 0) -> list[np.ndarray]:
    """Corners of the box [lo, hi]: all of them when there are at most ``limit``, else
    the all-low and all-high corners and ``limit − 2`` random ones (seeded)."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    k = len(lo)
    if 2 ** k <= limit:
        return [np.where(np.array(bits, dtype=bool), hi, lo)
                for bits in itertools.product((0, 1), repeat=k)]
    rng = np.random.default_rng(seed)
    out = [lo.copy(), hi.copy()]
    for _ in range(limit - 2):
        out.append(np.where(rng.integers(0, 2, k).astype(bool), hi, lo))
    return out


@dataclass(frozen=True)
class Infeasible:
    """The first trajectory sample no tension set can realise."""

    index: int
    t_s: float
    x: tuple[float, ...]
    which: str


def first_infeasible(robot, ts: np.ndarray, xs: np.ndarray, xds: np.ndarray,  # noqa: ANN001
                     xdds: np.ndarray, param_sets: dict[str, ParameterSet], lo: np.ndarray,
                     hi: np.ndarray, w_ext: np.ndarray | None = None, stride: int = 10,
                     measured: ParameterSet | None = None) -> Infeasible | None:
    """The first sample (every ``stride``-th, and the last) whose desired motion needs
    tensions outside [lo, hi] under one of ``param_sets`` (name -> parameters), or None.

    With ``measured`` (the plant's geometry) Ĵᵀ is formed as the law forms it: the
    regressor at the cable lengths the encoders would read, times each set's θ_k (so a
    wrong anchor estimate is judged with the true lengths, not a consistent geometry).
    """
    wext = np.zeros(robot.n) if w_ext is None else np.asarray(w_ext, dtype=float)
    if not param_sets:
        return None
    names = list(param_sets)
    # every set at once when they have the same shapes (one robot's parameters); else each
    # set on its own, as a set of the wrong size is then reported infeasible by name
    try:
        kins: np.ndarray | None = np.array([np.asarray(ps.kin, dtype=float)
                                            for ps in param_sets.values()])
        dyns: np.ndarray | None = np.array([np.asarray(ps.dyn, dtype=float)
                                            for ps in param_sets.values()])
    except ValueError:
        kins = dyns = None
    idx = list(range(0, len(ts), max(1, stride)))
    if idx[-1] != len(ts) - 1:
        idx.append(len(ts) - 1)
    for i in idx:
        x = np.asarray(xs[i], dtype=float)
        terms = None
        if measured is not None:
            try:
                terms = robot.jt_terms_from_lengths(x, robot.cable_lengths(x, measured))
            except ValueError:
                return Infeasible(i, float(ts[i]), tuple(float(v) for v in x), "measured model")
        # the regressor depends on the motion only: once per sample, for every set
        try:
            ym: np.ndarray | None = robot.dyn_regressor(x, xds[i], xdds[i], xds[i])
        except (ValueError, np.linalg.LinAlgError):
            ym = None
        if ym is None:
            return Infeasible(i, float(ts[i]), tuple(float(v) for v in x), names[0])
        if terms is not None and kins is not None and dyns is not None:
            # every set at once (the same lengths, each set's anchors and dynamics)
            a = terms[0][None] + np.einsum("kl,lnm->knm", kins, terms[1])
            try:
                ok = wrench_feasible_batch(a, dyns @ ym.T - wext, lo, hi)
            except (ValueError, np.linalg.LinAlgError):
                ok = None
            if ok is not None:
                if not ok.all():
                    return Infeasible(i, float(ts[i]), tuple(float(v) for v in x),
                                      names[int(np.argmin(ok))])
                continue
        for name, ps in param_sets.items():
            try:
                if terms is None:
                    a = robot.wrench_matrix(x, ps)
                else:
                    a = terms[0] + np.tensordot(np.asarray(ps.kin, dtype=float), terms[1], axes=1)
                w = ym @ ps.dyn - wext
                ok1 = wrench_feasible(a, w, lo, hi)
            except (ValueError, np.linalg.LinAlgError):
                ok1 = False
            if not ok1:
                return Infeasible(i, float(ts[i]), tuple(float(v) for v in x), name)
    return None


def grid_feasible(robot, axes: Sequence[np.ndarray], fixed: np.ndarray,  # noqa: ANN001
                  dims: Sequence[int], params: ParameterSet, lo: np.ndarray, hi: np.ndarray,
                  w_ext: np.ndarray | None = None, acc_margin: float = 0.0,
                  orientations: Sequence[np.ndarray] = ()) -> np.ndarray:
    """Feasibility on the grid of ``axes`` over task dimensions ``dims`` (other
    coordinates from ``fixed``); with ``orientations`` (offsets added to the orientation
    coordinates) a point counts only when feasible at every one. Boolean array with
    one axis per entry of ``axes``."""
    shape = tuple(len(a) for a in axes)
    out = np.zeros(shape, dtype=bool)
    rot_dims = list(range(3, robot.n)) if robot.n == 6 else ([2] if robot.n == 3 else [])
    offs = [np.zeros(len(rot_dims))] + [np.asarray(o, dtype=float) for o in orientations]
    for idx in itertools.product(*(range(s) for s in shape)):
        x = np.asarray(fixed, dtype=float).copy()
        for k, d in enumerate(dims):
            x[d] = axes[k][idx[k]]
        ok = True
        for o in offs:
            xo = x.copy()
            if rot_dims:
                xo[rot_dims] += o
            if not pose_feasible(robot, xo, params, lo, hi, w_ext, acc_margin):
                ok = False
                break
        out[idx] = ok
    return out
