"""Theorem 1 for described cable robots, arranged for the 1 kHz path.

Same law as :class:`control.laws.Theorem1` (held equal to it to 1e-9 in tests), with
the regressor never built: Ĵᵀ is formed directly from the *estimated* anchors and the
measured lengths (Ĵᵀ = Y0 + Σ θ̂_k Y_k, columns [(â_i − p − R b_i)/l_i ;
Hᵀ(R b_i × (â_i − p))/l_i]), and the kinematic adaptation's sᵀ Y_k u, for the parameter
k at coordinate c of cable i's anchor, is (u_i/l_i)·(s_p + (H s_r) × R b_i)[c] — one
cross product per cable instead of ℓ (n × m) matrices. ``paradapt bench``
(``benchmarks/described_step.py``) times it against the generic numpy step.

For spatial robots with one cable per actuator, the whole usual cycle runs as one
compiled call when numba is installed (:mod:`control.described_kernels`; equal to this
numpy step to rounding, tested); cycles the kernel does not cover (the distribution's
exact enumeration, the conditioning guard) and every robot without numba run the numpy
step below.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from control.laws import SINGULAR_CONDITION, LawState, Theorem1
from control.robots.rigid_body import _cross, _cross2, _rot2, hat, rotation_and_jacobians
from control.tension import saturate
from control.types import Command, Measurement, Reference


class DescribedTheorem1(Theorem1):
    """Theorem 1 on a :class:`control.robots.described.DescribedCableRobot`."""

    name = "theorem1"

    def __post_init__(self) -> None:
        super().__post_init__()
        r = self.robot
        if not hasattr(r, "_occ"):
            raise ValueError(f"DescribedTheorem1 needs a described robot; {r.name} is not one")
        g = self.gains
        self._k1 = np.asarray(g.K1, dtype=float)
        self._k2 = np.asarray(g.K2, dtype=float)
        self._gm = np.asarray(g.Gamma, dtype=float)
        self._gk = np.asarray(g.gamma_k, dtype=float)
        self._bk = (np.asarray(self.box_k[0]), np.asarray(self.box_k[1]))
        self._bm = (np.asarray(self.box_m[0]), np.asarray(self.box_m[1]))
        occ = r._occ  # noqa: SLF001 - the same package's data
        self._ko, self._io, self._co = occ[:, 0], occ[:, 1], occ[:, 2]
        self._ell = len(r.kin_names)
        cfg = self.effort
        self._lo = np.maximum(r.effort_min, cfg.u_min)
        self._hi = np.minimum(r.effort_max, cfg.u_max)
        self._level = cfg.mu2 / (cfg.mu1 + cfg.mu2)
        self._kernel = self._compiled_setup()

    def _compiled_setup(self) -> object | None:
        """Buffers and constants of the compiled step, or None where it does not apply."""
        from control import described_kernels as dk

        r: Any = self.robot  # a DescribedCableRobot (checked in __post_init__)
        if (r.kind != "xyz" or r.grouped
                or not np.array_equal(r._act, np.arange(r.m))):  # noqa: SLF001
            return None
        ks = dk.compiled_kernels()
        if ks is None:
            return None
        cfg = self.effort
        mc = r.m
        self._c_const = (
            np.ascontiguousarray(r._a_const, dtype=float),  # noqa: SLF001
            np.ascontiguousarray(r._occ, dtype=np.int64),  # noqa: SLF001
            np.ascontiguousarray(r._b, dtype=float),  # noqa: SLF001
            np.ascontiguousarray(r._r0, dtype=float),  # noqa: SLF001
            np.asarray(r._g, dtype=float),  # noqa: SLF001
            self._k1 * np.ones(r.n), self._k2 * np.ones(r.n),
            self._gm * np.ones(len(self.theta_m0)), self._gk * np.ones(self._ell),
            np.array(self.box_m, dtype=float), np.array(self.box_k, dtype=float),
            np.asarray(self.theta_m_nom, dtype=float),
            np.asarray(self.theta_k_nom, dtype=float),
            np.array([self._lo, self._hi, np.asarray(cfg.limit_lo, dtype=float),
                      np.asarray(cfg.limit_hi, dtype=float)]).reshape(4, mc))
        self._c_out = (np.empty((r.n, mc)), np.empty((r.n, len(self.theta_m0))), np.empty(r.n),
                       np.empty(mc), np.empty(r.n), np.empty(r.n), np.empty(self._ell),
                       np.empty(len(self.theta_m0)), np.empty(4))
        self._c_flg = np.zeros(2, dtype=np.int64)
        self._c_prm = np.zeros(11)
        return ks["step"]

    def update(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: LawState) -> tuple[Command, LawState]:
        if self._kernel is None:
            return self._update_numpy(t, dt, meas, ref, state)
        from control import described_kernels as dk

        g = self.gains
        a, bb = self._coef
        prm = self._c_prm
        prm[:] = (g.delta, g.rho, a, bb, dt, self._level, self.adapt.max_condition,
                  self.adapt.leakage_per_s, t, state.hold_until_s, self.adapt.hold_after_clip_s)
        flg = self._c_flg
        flg[0] = self.adaptive
        flg[1] = self.adapt.on_saturation == "freeze"
        out = self._c_out
        self._kernel(np.asarray(meas.x, dtype=float), np.asarray(meas.q, dtype=float),  # type: ignore[operator]
                     np.asarray(ref.x, dtype=float), np.asarray(ref.xd, dtype=float),
                     np.asarray(ref.xdd, dtype=float), np.asarray(state.qc, dtype=float),
                     np.asarray(state.theta_k, dtype=float),
                     np.asarray(state.theta_m, dtype=float), *self._c_const, prm, flg, *out)
        u, nu, qc_new, thk, thm, res = out[3:]
        st, cond, nsat_f, until = res.tolist()
        if st != dk.DONE:
            return self._update_numpy(t, dt, meas, ref, state)
        nsat = int(nsat_f)
        if self.adaptive:  # the kernel copied the estimates where the adaptation was held
            th_k, th_m = tuple(thk.tolist()), tuple(thm.tolist())
        else:
            th_k, th_m = state.theta_k, state.theta_m
        new = LawState(tuple(qc_new.tolist()), th_k, th_m, state.saturations + (nsat > 0),
                       state.infeasible, until)
        return Command(u.copy(), nu.copy(), nsat, True, cond), new

    def _update_numpy(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: LawState) -> tuple[Command, LawState]:
        from control.distribution import distribute_wrench

        r = self.robot
        g = self.gains
        x = np.asarray(meas.x, dtype=float)
        e = x - ref.x
        qc = np.asarray(state.qc)
        nu = qc + g.delta * e
        lengths = r.measured_lengths(x, meas.q)  # type: ignore[attr-defined]
        if not np.all(lengths > 0.0):
            raise ValueError(f"non-positive cable length {lengths.tolist()} m")
        inv = 1.0 / lengths
        th_k = np.asarray(state.theta_k)
        ahat = r._anchors(th_k)  # type: ignore[attr-defined]  # noqa: SLF001
        kind = r.kind  # type: ignore[attr-defined]
        d = r.d  # type: ignore[attr-defined]
        b = r._b  # type: ignore[attr-defined]  # noqa: SLF001
        n = r.n
        jt = np.empty((n, r.mc))  # type: ignore[attr-defined]
        t_mat = None
        if kind == "xy":
            p = x[:2]
            rb = b
        elif kind == "xyth":
            p = x[:2]
            rb = b @ _rot2(float(x[2])).T
        else:
            p = x[:3]
            phi = x[3:6]
            rot, t_mat, t_dot = rotation_and_jacobians(
                phi, np.asarray(ref.xd, dtype=float)[3:6], r._r0)  # type: ignore[attr-defined]  # noqa: SLF001
            rb = b @ rot.T
        ap = ahat - p
        jt[:d] = ((ap - rb) * inv[:, None]).T
        if kind == "xyth":
            jt[2] = _cross2(rb, ap) * inv
        elif kind == "xyz":
            jt[3:] = t_mat.T @ (_cross(rb, ap) * inv[:, None]).T  # type: ignore[union-attr]
        if r.grouped:  # type: ignore[attr-defined]
            jt = jt @ r._group  # type: ignore[attr-defined]  # noqa: SLF001
        xd = np.asarray(ref.xd, dtype=float)
        xdd = np.asarray(ref.xdd, dtype=float)
        if kind == "xyz":  # R and T already computed
            assert t_mat is not None
            ym = r._regressor_xyz(x, xd, xdd, xd, rot, t_mat,  # type: ignore[attr-defined]  # noqa: SLF001
                                  t_dot)
        else:
            ym = r.dyn_regressor(x, xd, xdd, xd)
        th_m = np.asarray(state.theta_m)
        w = ym @ th_m - self._k1 * nu - self._k2 * e
        # the conditioning guard of Law._effort: no inverse of an ill-conditioned Ĵᵀ
        if np.all(np.isfinite(jt)):
            sv = np.linalg.svd(jt, compute_uv=False)
            cond = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else math.inf
            if not cond <= SINGULAR_CONDITION:
                cond = math.inf
        else:
            cond = math.inf
        well = cond <= self.adapt.max_condition
        if well:
            u_arr, feasible = distribute_wrench(jt, w, self._lo, self._hi, self._level)
            u, nsat = saturate(u_arr.tolist(), self.effort.limit_lo, self.effort.limit_hi)
        else:
            u, nsat, feasible = list(self._safe_u), 0, False
        hold, until = self._hold(t, nsat, feasible, state)
        if self.adaptive and well and not hold:
            s = nu + g.rho * np.tanh(e)
            new_m = np.minimum(np.maximum(th_m - dt * self._gm * (ym.T @ s), self._bm[0]),
                               self._bm[1])
            uc = np.asarray(u)[r._act] * inv  # type: ignore[attr-defined]  # noqa: SLF001
            if kind == "xy":
                gvec = s[None, :2] * uc[:, None]
            elif kind == "xyth":
                sr = float(s[2])
                gvec = (s[None, :2] + sr * np.column_stack([-rb[:, 1], rb[:, 0]])) * uc[:, None]
            else:
                assert t_mat is not None
                hs = t_mat @ s[3:]
                # (H s_r) × r_i for every cable: r_i @ [H s_r]×ᵀ
                gvec = (s[None, :3] + rb @ hat(hs).T) * uc[:, None]
            grad = np.bincount(self._ko, weights=gvec[self._io, self._co], minlength=self._ell)
            new_k = th_k + dt * self._gk * grad
            sigma = self.adapt.leakage_per_s
            if sigma > 0.0:  # the σ-modification of Law._adapt
                new_m = th_m - dt * self._gm * (ym.T @ s) - dt * sigma * (
                    th_m - np.asarray(self.theta_m_nom))
                new_m = np.minimum(np.maximum(new_m, self._bm[0]), self._bm[1])
                new_k = new_k - dt * sigma * (th_k - np.asarray(self.theta_k_nom))
            new_k = np.minimum(np.maximum(new_k, self._bk[0]), self._bk[1])
            th_k_t = tuple(new_k.tolist())
            th_m_t = tuple(new_m.tolist())
        else:
            th_k_t, th_m_t = state.theta_k, state.theta_m
        a, bb = self._coef
        new = LawState(tuple((a * qc + bb * e).tolist()), th_k_t, th_m_t,
                       state.saturations + (nsat > 0), state.infeasible + (not feasible), until)
        return Command(np.asarray(u), nu, nsat, feasible, cond), new

