"""ARAS-Diamond: the 2-DOF spherical parallel robot of the paper's section IV-B.

Geometry (the robot authors' published model; the paper leaves it out): every joint
axis passes through the remote centre of motion (RCM), the origin of the base frame.

* base axis ``a = z``; proximal distal-axes ``c = u(θ1)``, ``b = u(θ2)`` with
  ``u(θ) = [sin α cos θ, sin α sin θ, cos α]``; end-effector axis
  ``d = [sin γ cos φ, sin γ sin φ, cos γ]``; α = β = π/4.
* loop closure ``u(θ_i)·d = cos β`` gives ``θ1 = φ + A``, ``θ2 = φ − A`` with
  ``A = acos((cos β − cos γ cos α)/(sin γ sin α))``, A > 0.
* links: 1 turns with θ2 (axes a, b); 2 turns with θ1 (axes a, c); 3 is the distal
  link between b and d; 4 between c and d. A link with body-fixed axes (p, q), p the
  one nearer the base, has the frame ``R = [unit((p×q)×p), unit(p×q), p]``.

Task coordinates x = [φ, γ] (rad); actuator positions q = [θ1, θ2] (rad); efforts are
joint torques [τ1, τ2] (N·m). For α = β = π/4 the workspace is 0 < γ < π/2: at γ = π/2
the two proximal links fold onto each other (sin A = 0), beyond it A is not real.

Dynamics (45) re-derived (the printed C lacks the derivative of J_ω): every link turns
about the fixed RCM, so with ω_i = J_ωi ẋ and ⁰I_Ai = R_i I_Ai R_iᵀ,

* ``M = Σ J_ωiᵀ ⁰I_Ai J_ωi``,
* ``C = Σ J_ωiᵀ (⁰I_Ai J̇_ωi + (J_ωi ẋ)× ⁰I_Ai J_ωi)`` (Euler's equations projected on
  J_ωi; with it Ṁ − 2C is skew-symmetric),
* ``G = −Σ J_ωiᵀ (R_i m_i ρ_i)× g`` (the gradient of ``U = −Σ gᵀ R_i m_i ρ_i``).

All three are evaluated in the link frames (B_i = R_iᵀ J_ωi), which is where the
36 parameters (46)–(47) enter linearly. Viscous friction ``F_v ẋ`` (Table II) is a
separate diagonal term with two more parameters.

Kinematic regressor: the paper's (43)–(44) print the second row of Jᵀ with the wrong
sign for this γ convention; :meth:`ArasDiamond.jt_terms` returns the sign that equals
the transposed finite-difference Jacobian ∂q/∂x of the inverse kinematics (see there).

Pure numpy: no I/O, no clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from control.guard import adaptation_hold, condition_guard
from control.jit import LazyKernels, rebind
from control.robots.base import ParameterSet, RobotModel

# --------------------------------------------------------------------------- constants

#: design angles of the spherical mechanism, rad
ALPHA_RAD = math.pi / 4
BETA_RAD = math.pi / 4

#: gravity of the simulated plant and of ``inverse_dynamics`` by default, m/s², base
#: frame (the base axis z is horizontal; the robot authors' own model uses [0, -10, 0])
GRAVITY_DEFAULT = (0.0, -9.81, 0.0)

#: |sin γ| and sin A below this are refused as a pole / singular pose (dimensionless).
#: At sin A = 1e-6 the inverse Jacobian already amplifies the γ force 10⁶-fold.
SINGULAR_TOL = 1e-6

#: Remark 1 gains (49) for the Slotine-Li law (16)–(17): K = 4 I (on S), Π = 8 I (in
#: S = dX̃/dt + Π X̃), Γ = I (dynamic adaptation), γ_1 = 3 (kinematic adaptation)
PAPER_GAINS_REMARK1: dict[str, float] = {"K": 4.0, "Pi": 8.0, "Gamma": 1.0, "gamma_k": 3.0}

#: trajectory (48): x_d(t) = offset + amplitude sin(ω t) per axis (φ, γ), rad and rad/s
TRAJECTORY_48: dict[str, tuple[float, float]] = {
    "offset_rad": (math.pi / 2, math.pi / 3),
    "amplitude_rad": (math.pi / 9, math.pi / 9),
    "omega_rad_s": (1.0, 1.0),
}

#: the paper's perturbations of the controllers' initial estimates (relative)
PERTURBATION_KIN = 0.10
PERTURBATION_DYN = 0.20

#: joint torque limit, N·m, symmetric. Trajectory (48) needs at most ≈ 0.55 N·m (mostly
#: holding the links against g = 9.81 m/s², friction adds < 0.01 N·m) with the true
#: parameters (tests/control/test_diamond.py::test_effort_limits_cover_trajectory_48), so
#: ±2 N·m leaves a 3.6× margin for the adaptive laws' transients while staying a
#: realistic rating for a small geared servo.
TORQUE_LIMIT_NM = 2.0

#: margin around the region of trajectory (48) over which the model bounds are sampled, rad
BOUNDS_MARGIN_RAD = math.radians(5.0)

#: Table II viscous friction in task space [φ, γ], N·m·s/rad
FRICTION_TABLE2 = (0.034, 0.008)

# link data of the published model, in link order 1..4
_MASS_KG = (0.1170118419, 0.1121923268, 0.1555782254, 0.1453301931)
_COM_DIST_M = (0.252, 0.228, 0.276, 0.204)
_COM_TILT_DEG = (22.9518, 22.6335, 22.8026, 22.5)
_I_COM_EXACT = (
    (6.4413629155e-4, 6.3501139794e-4, 1.7161749378e-5),
    (5.3590531389e-4, 5.2840271497e-4, 1.5074544696e-5),
    (9.8499010048e-4, 9.3427520943e-4, 6.1016538598e-5),
    (7.5779670437e-4, 7.496980046e-4, 2.3482517406e-5),
)
# Table II as printed, except Izz of links 1 and 4 (printed 10x too large: a typo)
_FM_TABLE2 = ((0.011, 0.0, 0.027), (0.009, 0.0, 0.023), (0.016, 0.0, 0.039), (0.011, 0.0, 0.027))
_I_COM_TABLE2 = (
    (6.440e-4, 6.350e-4, 1.716e-5),
    (5.359e-4, 5.284e-4, 0.150e-4),
    (9.849e-4, 9.342e-4, 0.610e-4),
    (7.577e-4, 7.496e-4, 2.348e-5),
)

N_RIGID = 36  # rigid-body parameters (46)–(47)
_PARAM_SETS = ("table2", "published")


def _link_names() -> tuple[str, ...]:
    names: list[str] = []
    for i in range(1, 5):
        names += [f"m{i}rho{i}_x", f"m{i}rho{i}_y", f"m{i}rho{i}_z"]
        names += [f"I{i}_{c}" for c in ("xx", "xy", "xz", "yy", "yz", "zz")]
    return tuple(names)


DYN_NAMES: tuple[str, ...] = _link_names() + ("fv_phi", "fv_gamma")


def _rigid_vector(fm: Sequence[Sequence[float]], i_com: Sequence[Sequence[float]]) -> np.ndarray:
    """36-vector (46)–(47) from first moments h_i = m_i ρ_i (kg·m) and diagonal CoM inertias.

    The inertia about the RCM follows from the parallel-axis theorem,
    ``I_A = I_c + (|h|² E − h hᵀ)/m`` with the link masses of the published model.
    """
    out = []
    for h_list, ic, mass in zip(fm, i_com, _MASS_KG, strict=True):
        h = np.asarray(h_list, dtype=float)
        ia = np.diag(ic) + (h @ h * np.eye(3) - np.outer(h, h)) / mass
        out += [*h, ia[0, 0], ia[0, 1], ia[0, 2], ia[1, 1], ia[1, 2], ia[2, 2]]
    return np.array(out)


def _published_fm() -> list[list[float]]:
    fm = []
    for mass, dist, tilt in zip(_MASS_KG, _COM_DIST_M, _COM_TILT_DEG, strict=True):
        t = math.radians(tilt)
        fm.append([mass * dist * math.sin(t), 0.0, mass * dist * math.cos(t)])
    return fm


def rigid_parameters(name: str) -> np.ndarray:
    """The 36 rigid-body parameters of a shipped set, in (46)–(47) order (SI).

    Args:
        name: ``"table2"`` (the paper's Table II, Izz typo of links 1 and 4 corrected,
            CoM inertias moved to the RCM with the published masses) or
            ``"published"`` (the exact values of the robot authors' model).
    Raises:
        ValueError: unknown name.
    """
    if name == "table2":
        return _rigid_vector(_FM_TABLE2, _I_COM_TABLE2)
    if name == "published":
        return _rigid_vector(_published_fm(), _I_COM_EXACT)
    raise ValueError(f"unknown ARAS-Diamond parameter set {name!r}; known: {list(_PARAM_SETS)}")


# --------------------------------------------------------------------------- kinematics


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of 3-vectors (rows broadcast), cheaper than np.cross for tiny arrays."""
    return np.stack(
        (
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ),
        axis=-1,
    )


def _skew(w: np.ndarray) -> np.ndarray:
    """[w]× for w of shape (..., 3): shape (..., 3, 3)."""
    z = np.zeros(w.shape[:-1])
    return np.stack(
        (
            np.stack((z, -w[..., 2], w[..., 1]), axis=-1),
            np.stack((w[..., 2], z, -w[..., 0]), axis=-1),
            np.stack((-w[..., 1], w[..., 0], z), axis=-1),
        ),
        axis=-2,
    )


def _pose(x: np.ndarray | Sequence[float]) -> tuple[float, float]:
    """(φ, γ) as floats, or ValueError for a wrong shape or a non-finite value."""
    arr = np.asarray(x, dtype=float)
    if arr.shape != (2,):
        raise ValueError(f"ARAS-Diamond pose x must have shape (2,) = [phi, gamma]; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"ARAS-Diamond pose x = {arr.tolist()} is not finite")
    return float(arr[0]), float(arr[1])


def _half_angle(phi: float, gamma: float, alpha: float) -> tuple[float, float]:
    """(sin A, cos A) of the loop closure at (φ, γ), or ValueError naming why not."""
    s_g = math.sin(gamma)
    if abs(s_g) < SINGULAR_TOL:
        raise ValueError(
            f"ARAS-Diamond pose [phi, gamma] = [{phi:.6g}, {gamma:.6g}] rad: gamma is at a pole "
            f"(|sin gamma| = {abs(s_g):.3g} < {SINGULAR_TOL:g}); phi is undefined there"
        )
    if not 0.0 < gamma < math.pi:
        raise ValueError(
            f"ARAS-Diamond pose [phi, gamma] = [{phi:.6g}, {gamma:.6g}] rad is outside the "
            f"workspace: gamma must be in (0, pi) (0 < gamma < pi/2 for alpha = beta = pi/4)"
        )
    cos_a = (math.cos(BETA_RAD) - math.cos(gamma) * math.cos(alpha)) / (s_g * math.sin(alpha))
    if not -1.0 - 1e-12 <= cos_a <= 1.0 + 1e-12:  # rounding at the fold is not "no real A"
        raise ValueError(
            f"ARAS-Diamond pose [phi, gamma] = [{phi:.6g}, {gamma:.6g}] rad is outside the "
            f"workspace: no real A (cos A = {cos_a:.6g}, allowed [-1, 1]; "
            f"the workspace is 0 < gamma < pi/2 for alpha = beta = pi/4)"
        )
    cos_a = min(1.0, max(-1.0, cos_a))
    sin_a = math.sqrt(1.0 - cos_a * cos_a)
    if sin_a < SINGULAR_TOL:
        raise ValueError(
            f"ARAS-Diamond pose [phi, gamma] = [{phi:.6g}, {gamma:.6g}] rad is singular: "
            f"sin A = {sin_a:.3g} < {SINGULAR_TOL:g} (the proximal links fold onto each other)"
        )
    return sin_a, cos_a


class _Kin:
    """Angular-velocity Jacobians and frames of the four links at one pose.

    Attributes:
        theta: joint angles [θ1, θ2], rad.
        xi: ξ of (43) with the true A (dimensionless).
        rot: link rotation matrices ⁰R_i, shape (4, 3, 3).
        jw: base-frame angular-velocity Jacobians J_ωi, shape (4, 3, 2), rad/s per rad/s.
        jw_dot: dJ_ωi/dt along ẋ, shape (4, 3, 2) (only when ẋ was given).
    """

    __slots__ = ("theta", "xi", "rot", "jw", "jw_dot")

    def __init__(self, x: np.ndarray, alpha: float, xdot: np.ndarray | None) -> None:
        phi, gamma = _pose(x)
        sin_a, cos_a = _half_angle(phi, gamma, alpha)
        big_a = math.atan2(sin_a, cos_a)
        th1, th2 = phi + big_a, phi - big_a
        s_al, c_al = math.sin(alpha), math.cos(alpha)
        c_be, s_be = math.cos(BETA_RAD), math.sin(BETA_RAD)
        s_g, c_g, s_p, c_p = math.sin(gamma), math.cos(gamma), math.sin(phi), math.cos(phi)
        cot_g = c_g / s_g
        xi = (c_al / s_al - cos_a * cot_g) / sin_a
        self.theta = np.array([th1, th2])
        self.xi = xi

        s1, c1, s2, c2 = math.sin(th1), math.cos(th1), math.sin(th2), math.cos(th2)
        # Scalar arithmetic throughout: for 3-vectors it is several times faster than
        # numpy calls, and the simulator evaluates this at every integration step.
        b = (s_al * c2, s_al * s2, c_al)  # u(θ2), axis of link 1 / link 3
        c = (s_al * c1, s_al * s1, c_al)  # u(θ1), axis of link 2 / link 4
        d = (s_g * c_p, s_g * s_p, c_g)
        d_phi = (-s_g * s_p, s_g * c_p, 0.0)  # ∂d/∂φ
        d_gam = (c_g * c_p, c_g * s_p, -s_g)  # ∂d/∂γ
        s_ad = c_al - c_g * c_be  # (a×d)·(b×d) = (a×d)·(c×d) on the loop
        inv = 1.0 / (s_be * s_be)
        # θ̇2 = φ̇ + ξ γ̇ drives links 1 and 3, θ̇1 = φ̇ − ξ γ̇ links 2 and 4
        rows = ((1.0, xi), (1.0, -xi))
        jw = []
        rot: list[tuple[tuple[float, ...], ...]] = [
            ((c2, -s2, 0.0), (s2, c2, 0.0), (0.0, 0.0, 1.0)),
            ((c1, -s1, 0.0), (s1, c1, 0.0), (0.0, 0.0, 1.0)),
        ]
        lams = []
        for p, (r0, r1) in ((b, rows[0]), (c, rows[1])):
            n = _cross3(p, d)
            lam = ((_dot3(n, d_phi) - s_ad * r0) * inv, (_dot3(n, d_gam) - s_ad * r1) * inv)
            lams.append((n, lam))
            jw.append(
                (
                    (p[0] * lam[0], p[0] * lam[1]),
                    (p[1] * lam[0], p[1] * lam[1]),
                    (r0 + p[2] * lam[0], r1 + p[2] * lam[1]),
                )
            )
            nn = 1.0 / math.sqrt(_dot3(n, n))
            e2 = (n[0] * nn, n[1] * nn, n[2] * nn)
            e1 = _cross3(e2, p)
            rot.append(tuple(zip(e1, e2, p, strict=True)))
        z2 = (0.0, 0.0)
        self.jw = np.array([(z2, z2, rows[0]), (z2, z2, rows[1]), jw[0], jw[1]])
        self.rot = np.array(rot)

        if xdot is None:
            self.jw_dot = None
            return
        v_phi, v_g = float(xdot[0]), float(xdot[1])
        a_dot = -xi * v_g
        n_dot = sin_a * a_dot * cot_g + cos_a * v_g / (s_g * s_g)
        xi_dot = (n_dot - xi * cos_a * a_dot) / sin_a
        rows_dot = ((0.0, xi_dot), (0.0, -xi_dot))
        th2_dot, th1_dot = v_phi - a_dot, v_phi + a_dot
        b_dot = (-s_al * s2 * th2_dot, s_al * c2 * th2_dot, 0.0)
        c_dot = (-s_al * s1 * th1_dot, s_al * c1 * th1_dot, 0.0)
        d_dot = tuple(d_phi[k] * v_phi + d_gam[k] * v_g for k in range(3))
        d_phi_dot = (
            -s_g * c_p * v_phi - c_g * s_p * v_g,
            -s_g * s_p * v_phi + c_g * c_p * v_g,
            0.0,
        )
        d_gam_dot = (
            -c_g * s_p * v_phi - s_g * c_p * v_g,
            c_g * c_p * v_phi - s_g * s_p * v_g,
            -c_g * v_g,
        )
        s_ad_dot = c_be * s_g * v_g
        jwd = []
        for p, p_dot, (r0, r1), (rd0, rd1), (n, lam) in zip(
            (b, c), (b_dot, c_dot), rows, rows_dot, lams, strict=True
        ):
            n_dot3 = tuple(u + w for u, w in zip(_cross3(p_dot, d), _cross3(p, d_dot), strict=True))
            ld0 = (_dot3(n_dot3, d_phi) + _dot3(n, d_phi_dot) - s_ad_dot * r0 - s_ad * rd0) * inv
            ld1 = (_dot3(n_dot3, d_gam) + _dot3(n, d_gam_dot) - s_ad_dot * r1 - s_ad * rd1) * inv
            jwd.append(
                tuple(
                    (
                        p_dot[k] * lam[0] + p[k] * ld0 + (rd0 if k == 2 else 0.0),
                        p_dot[k] * lam[1] + p[k] * ld1 + (rd1 if k == 2 else 0.0),
                    )
                    for k in range(3)
                )
            )
        self.jw_dot = np.array([(z2, z2, rows_dot[0]), (z2, z2, rows_dot[1]), jwd[0], jwd[1]])

    def jw_dot_given(self) -> np.ndarray:
        """:attr:`jw_dot`, for the callers that built this with ẋ.

        Raises:
            ValueError: built without ẋ (``xdot=None``), so dJ_ωi/dt was not computed.
        """
        if self.jw_dot is None:
            raise ValueError("link kinematics built without xdot: dJ_w/dt is not available")
        return self.jw_dot


def _to_link(rot: np.ndarray, jac: np.ndarray) -> np.ndarray:
    """R_iᵀ J_i for each link: base-frame Jacobians (4, 3, 2) expressed in link frames."""
    return np.matmul(rot.transpose(0, 2, 1), jac)


_LinkFloats = tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]
"""One link's (B, P, Rᵀ) row-major floats, as :func:`_scalar_links` returns them."""


def _scalar_links(
    alpha: float, phi: float, gamma: float, v_phi: float, v_g: float
) -> tuple[float, list[_LinkFloats]]:
    """Float-only link kinematics at (x, ẋ): ξ and, per link, (B, P, Rᵀ) row-major.

    B = Rᵀ J_ω and P = Rᵀ dJ_ω/dt (along ẋ) are 3×2 (6 floats), Rᵀ is 3×3 (9 floats).
    Same derivation as :class:`_Kin`, specialised: links 1, 2 turn about z, so
    B = z ⊗ row; for the distal links, with R = [e1, e2, p] and J_ω = a ⊗ row + p ⊗ λ,
    the rows of B are ``e1_z row``, ``e2_z row`` and ``p_z row + λ``.

    Raises:
        ValueError: the pose is outside the workspace.
    """
    sin_a, cos_a = _half_angle(phi, gamma, alpha)
    s_al, c_al = math.sin(alpha), math.cos(alpha)
    c_be, s_be = math.cos(BETA_RAD), math.sin(BETA_RAD)
    inv = 1.0 / (s_be * s_be)
    s_g, c_g, s_p, c_p = math.sin(gamma), math.cos(gamma), math.sin(phi), math.cos(phi)
    cot_g = c_g / s_g
    xi = (c_al / s_al - cos_a * cot_g) / sin_a
    a_dot = -xi * v_g
    xi_dot = (sin_a * a_dot * cot_g + cos_a * v_g / (s_g * s_g) - xi * cos_a * a_dot) / sin_a
    big_a = math.atan2(sin_a, cos_a)
    th1, th2 = phi + big_a, phi - big_a
    s1, c1, s2, c2 = math.sin(th1), math.cos(th1), math.sin(th2), math.cos(th2)
    th2_dot, th1_dot = v_phi - a_dot, v_phi + a_dot
    d = (s_g * c_p, s_g * s_p, c_g)
    d_phi = (-s_g * s_p, s_g * c_p, 0.0)
    d_gam = (c_g * c_p, c_g * s_p, -s_g)
    d_dot = (
        d_phi[0] * v_phi + d_gam[0] * v_g,
        d_phi[1] * v_phi + d_gam[1] * v_g,
        d_phi[2] * v_phi + d_gam[2] * v_g,
    )
    d_phi_dot = (-s_g * c_p * v_phi - c_g * s_p * v_g, -s_g * s_p * v_phi + c_g * c_p * v_g, 0.0)
    d_gam_dot = (-c_g * s_p * v_phi - s_g * c_p * v_g, c_g * c_p * v_phi - s_g * s_p * v_g, -c_g * v_g)
    s_ad = c_al - c_g * c_be
    s_ad_dot = c_be * s_g * v_g
    links: list[_LinkFloats] = []
    # proximal: link 1 turns with θ2 (row [1, ξ]), link 2 with θ1 (row [1, -ξ])
    for sgn, cth, sth in ((1.0, c2, s2), (-1.0, c1, s1)):
        links.append(
            (
                (0.0, 0.0, 0.0, 0.0, 1.0, sgn * xi),
                (0.0, 0.0, 0.0, 0.0, 0.0, sgn * xi_dot),
                (cth, sth, 0.0, -sth, cth, 0.0, 0.0, 0.0, 1.0),
            )
        )
    # distal: link 3 on b = u(θ2) with row [1, ξ]; link 4 on c = u(θ1) with row [1, -ξ]
    for sgn, cth, sth, th_dot in ((1.0, c2, s2, th2_dot), (-1.0, c1, s1, th1_dot)):
        p = (s_al * cth, s_al * sth, c_al)
        p_dot = (-s_al * sth * th_dot, s_al * cth * th_dot, 0.0)
        r1, rd1 = sgn * xi, sgn * xi_dot
        n = _cross3(p, d)
        lam0 = (_dot3(n, d_phi) - s_ad) * inv
        lam1 = (_dot3(n, d_gam) - s_ad * r1) * inv
        pd_d = _cross3(p_dot, d)
        p_dd = _cross3(p, d_dot)
        n_dot = (pd_d[0] + p_dd[0], pd_d[1] + p_dd[1], pd_d[2] + p_dd[2])
        ld0 = (_dot3(n_dot, d_phi) + _dot3(n, d_phi_dot) - s_ad_dot) * inv
        ld1 = (_dot3(n_dot, d_gam) + _dot3(n, d_gam_dot) - s_ad_dot * r1 - s_ad * rd1) * inv
        nn = 1.0 / math.sqrt(_dot3(n, n))
        e2 = (n[0] * nn, n[1] * nn, n[2] * nn)
        e1 = _cross3(e2, p)
        e1pd, e2pd = _dot3(e1, p_dot), _dot3(e2, p_dot)  # and p·ṗ = 0
        links.append(
            (
                (e1[2], e1[2] * r1, e2[2], e2[2] * r1, p[2] + lam0, p[2] * r1 + lam1),
                (
                    e1pd * lam0,
                    e1[2] * rd1 + e1pd * lam1,
                    e2pd * lam0,
                    e2[2] * rd1 + e2pd * lam1,
                    ld0,
                    p[2] * rd1 + ld1,
                ),  # fmt: skip
                (*e1, *e2, *p),
            )
        )
    return xi, links


def _scalar_accel(
    alpha: float, theta: np.ndarray, fv_phi: float, fv_gam: float, g: np.ndarray
) -> Callable[..., tuple[float, float]]:
    """Float-only forward dynamics; see :meth:`ArasDiamond.accel_function`."""
    prm = [tuple(float(v) for v in theta[9 * k : 9 * k + 9]) for k in range(4)]
    gx, gy, gz = (float(v) for v in g)

    def accel(
        phi: float, gamma: float, v_phi: float, v_g: float, tau1: float, tau2: float
    ) -> tuple[float, float]:
        xi, links = _scalar_links(alpha, phi, gamma, v_phi, v_g)
        m00 = m01 = m11 = f0 = f1 = 0.0
        for ((b00, b01, b10, b11, b20, b21), pm, rt), lk in zip(links, prm, strict=True):
            hx, hy, hz, ixx, ixy, ixz, iyy, iyz, izz = lk
            pv0 = pm[0] * v_phi + pm[1] * v_g
            pv1 = pm[2] * v_phi + pm[3] * v_g
            pv2 = pm[4] * v_phi + pm[5] * v_g
            w0 = b00 * v_phi + b01 * v_g
            w1 = b10 * v_phi + b11 * v_g
            w2 = b20 * v_phi + b21 * v_g
            ib00 = ixx * b00 + ixy * b10 + ixz * b20
            ib10 = ixy * b00 + iyy * b10 + iyz * b20
            ib20 = ixz * b00 + iyz * b10 + izz * b20
            ib01 = ixx * b01 + ixy * b11 + ixz * b21
            ib11 = ixy * b01 + iyy * b11 + iyz * b21
            ib21 = ixz * b01 + iyz * b11 + izz * b21
            m00 += b00 * ib00 + b10 * ib10 + b20 * ib20
            m01 += b00 * ib01 + b10 * ib11 + b20 * ib21
            m11 += b01 * ib01 + b11 * ib11 + b21 * ib21
            iw0 = ixx * w0 + ixy * w1 + ixz * w2
            iw1 = ixy * w0 + iyy * w1 + iyz * w2
            iw2 = ixz * w0 + iyz * w1 + izz * w2
            gl0 = rt[0] * gx + rt[1] * gy + rt[2] * gz
            gl1 = rt[3] * gx + rt[4] * gy + rt[5] * gz
            gl2 = rt[6] * gx + rt[7] * gy + rt[8] * gz
            in0 = ixx * pv0 + ixy * pv1 + ixz * pv2 + w1 * iw2 - w2 * iw1 + gl1 * hz - gl2 * hy
            in1 = ixy * pv0 + iyy * pv1 + iyz * pv2 + w2 * iw0 - w0 * iw2 + gl2 * hx - gl0 * hz
            in2 = ixz * pv0 + iyz * pv1 + izz * pv2 + w0 * iw1 - w1 * iw0 + gl0 * hy - gl1 * hx
            f0 += b00 * in0 + b10 * in1 + b20 * in2
            f1 += b01 * in0 + b11 * in1 + b21 * in2
        rhs0 = tau1 + tau2 - f0 - fv_phi * v_phi
        rhs1 = xi * (tau2 - tau1) - f1 - fv_gam * v_g
        det = m00 * m11 - m01 * m01  # M is symmetric positive definite: det > 0
        return (m11 * rhs0 - m01 * rhs1) / det, (m00 * rhs1 - m01 * rhs0) / det

    return accel


def _scalar_regressor(
    alpha: float,
    g: tuple[float, float, float],
    x: tuple[float, float],
    v: tuple[float, float],
    s1: tuple[float, float],
    s2: tuple[float, float],
) -> list[list[float]]:
    """Y_m as two row lists of 38 floats; see :meth:`ArasDiamond.dyn_regressor`."""
    _, links = _scalar_links(alpha, x[0], x[1], v[0], v[1])
    gx, gy, gz = g
    row0: list[float] = []
    row1: list[float] = []
    for (b00, b01, b10, b11, b20, b21), pm, rt in links:
        # link-frame vectors: acc = B ξ1 + P ξ2, vel = B ξ2, w = B ẋ, g_l = Rᵀ g
        a0 = b00 * s1[0] + b01 * s1[1] + pm[0] * s2[0] + pm[1] * s2[1]
        a1 = b10 * s1[0] + b11 * s1[1] + pm[2] * s2[0] + pm[3] * s2[1]
        a2 = b20 * s1[0] + b21 * s1[1] + pm[4] * s2[0] + pm[5] * s2[1]
        u0 = b00 * s2[0] + b01 * s2[1]
        u1 = b10 * s2[0] + b11 * s2[1]
        u2 = b20 * s2[0] + b21 * s2[1]
        w0 = b00 * v[0] + b01 * v[1]
        w1 = b10 * v[0] + b11 * v[1]
        w2 = b20 * v[0] + b21 * v[1]
        gl0 = rt[0] * gx + rt[1] * gy + rt[2] * gz
        gl1 = rt[3] * gx + rt[4] * gy + rt[5] * gz
        gl2 = rt[6] * gx + rt[7] * gy + rt[8] * gz
        # 3-vectors multiplying each parameter: g_l × e_c for h, L(acc) + w × L(vel) for I
        cols = (
            (0.0, gl2, -gl1),
            (-gl2, 0.0, gl0),
            (gl1, -gl0, 0.0),
            (a0, w2 * u0, -w1 * u0),  # Ixx: (a0, 0, 0) + w × (u0, 0, 0); and so on
            (a1 - w2 * u0, a0 + w2 * u1, w0 * u0 - w1 * u1),
            (a2 + w1 * u0, -w0 * u0 + w2 * u2, a0 - w1 * u2),
            (-w2 * u1, a1, w0 * u1),
            (w1 * u1 - w2 * u2, a2 - w0 * u1, a1 + w0 * u2),
            (w1 * u2, -w0 * u2, a2),
        )
        for c0, c1, c2 in cols:
            row0.append(b00 * c0 + b10 * c1 + b20 * c2)
            row1.append(b01 * c0 + b11 * c1 + b21 * c2)
    row0 += [v[0], 0.0]
    row1 += [0.0, v[1]]
    return [row0, row1]


def _cross3(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot3(a: Sequence[float], b: Sequence[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _inertia_matrices(theta36: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(I_A of shape (4, 3, 3) about the RCM in link frames, first moments h of shape (4, 3))."""
    p = theta36.reshape(4, 9)
    h = p[:, :3]
    ixx, ixy, ixz, iyy, iyz, izz = (p[:, 3 + k] for k in range(6))
    inertia = np.stack(
        (
            np.stack((ixx, ixy, ixz), axis=-1),
            np.stack((ixy, iyy, iyz), axis=-1),
            np.stack((ixz, iyz, izz), axis=-1),
        ),
        axis=-2,
    )
    return inertia, h


def _linear_inertia(v: np.ndarray) -> np.ndarray:
    """L(v) of shape (..., 3, 6) with ``I v = L(v) [Ixx, Ixy, Ixz, Iyy, Iyz, Izz]``."""
    z = np.zeros(v.shape[:-1])
    v1, v2, v3 = v[..., 0], v[..., 1], v[..., 2]
    return np.stack(
        (
            np.stack((v1, v2, v3, z, z, z), axis=-1),
            np.stack((z, v1, z, v2, v3, z), axis=-1),
            np.stack((z, z, v1, z, v2, v3), axis=-1),
        ),
        axis=-2,
    )


# --------------------------------------------------------------------------- the model


class ArasDiamond(RobotModel):
    """The ARAS-Diamond eye-surgery robot (paper section IV-B) as a :class:`RobotModel`.

    θ_k = [cot α]; θ_m = the 36 rigid-body parameters (46)–(47) (per link: m_i ρ_i in
    kg·m, then Ixx, Ixy, Ixz, Iyy, Iyz, Izz about the RCM in the link frame, kg·m²) and
    the task-space viscous friction [fv_phi, fv_gamma] in N·m·s/rad.

    The plant (``forward_dynamics``, ``actuator_positions``, and the matrices when given
    a :class:`ParameterSet`) takes α = arccot(θ_k) from the set, so a set with another
    θ_k describes a robot with another α; ``dyn_regressor`` and ``inverse_dynamics``
    use the design α = π/4. β = π/4 always.

    Args:
        gravity: base-frame gravity vector, m/s² (default [0, -9.81, 0]).
    """

    name = "diamond"
    n = 2
    m = 2
    task_axes = ("phi", "gamma")
    task_unit = "rad"
    actuator_kind = "revolute"
    kin_names = ("cot_alpha",)
    dyn_names = DYN_NAMES

    def __init__(self, gravity: Sequence[float] | np.ndarray | None = None) -> None:
        self.gravity = _gravity_vector(gravity)
        self.effort_min = np.full(2, -TORQUE_LIMIT_NM)
        self.effort_max = np.full(2, TORQUE_LIMIT_NM)
        #: box of poses [φ, γ] (rad) that identification samples from (inside 0 < γ < π/2)
        self.sample_box = (np.array([-math.pi, 0.15]), np.array([math.pi, 1.45]))

    # --- parameter sets ---------------------------------------------------------
    def nominal_parameters(self) -> ParameterSet:
        """Table II ("table2" rigid-body set) with Table II friction; cot α = 1."""
        dyn = np.concatenate((rigid_parameters("table2"), FRICTION_TABLE2))
        return ParameterSet(kin=np.array([1.0]), dyn=dyn)  # cot(π/4), exactly

    def true_parameters(self) -> ParameterSet:
        """The published exact set with Table II friction; cot α = 1 (α = π/4)."""
        dyn = np.concatenate((rigid_parameters("published"), FRICTION_TABLE2))
        return ParameterSet(kin=np.array([1.0]), dyn=dyn)  # cot(π/4), exactly

    # --- kinematics ---------------------------------------------------------------
    def workspace_ok(self, x: np.ndarray) -> bool:
        """False for NaN, a pole of γ, no real A, or sin A ≈ 0 (design α)."""
        try:
            phi, gamma = _pose(x)
            _half_angle(phi, gamma, ALPHA_RAD)
        except ValueError:
            return False
        return True

    def actuator_positions(self, x: np.ndarray, params: ParameterSet) -> np.ndarray:
        """Joint angles [θ1, θ2] = [φ + A, φ − A] (rad), A > 0, α = arccot(params.kin[0]).

        Raises:
            ValueError: x outside the workspace (the message names the pose and why).
        """
        phi, gamma = _pose(x)
        sin_a, cos_a = _half_angle(phi, gamma, _alpha_of(params))
        big_a = math.atan2(sin_a, cos_a)
        return np.array([phi + big_a, phi - big_a])

    def forward_kinematics(self, q: np.ndarray, params: ParameterSet | None = None) -> np.ndarray:
        """Pose [φ, γ] (rad) from joint angles [θ1, θ2] (rad), on the branch 0 < γ < π.

        φ = (θ1 + θ2)/2; γ solves ``cos β = cos α cos γ + sin α sin γ cos A`` with
        A = (θ1 − θ2)/2, taking the solution with A > 0 of the inverse kinematics.

        Raises:
            ValueError: the joint angles admit no pose (|cos β| > R) or A ≤ 0.
        """
        qa = np.asarray(q, dtype=float)
        if qa.shape != (2,) or not np.all(np.isfinite(qa)):
            raise ValueError(f"joint angles q must be 2 finite values in rad; got {qa.tolist()}")
        alpha = ALPHA_RAD if params is None else _alpha_of(params)
        phi = 0.5 * (qa[0] + qa[1])
        big_a = 0.5 * (qa[0] - qa[1])
        if not SINGULAR_TOL <= big_a <= math.pi - SINGULAR_TOL:
            raise ValueError(
                f"joint angles {qa.tolist()} rad give A = (theta1 - theta2)/2 = {big_a:.6g}; "
                f"allowed ({SINGULAR_TOL:g}, pi - {SINGULAR_TOL:g}) (A > 0 branch)"
            )
        # cos β = P cos γ + Q sin γ = R cos(γ − δ): two roots; keep the ones that are
        # proper poses (0 < γ < π) and reproduce A, and take the smaller γ
        p_c, q_c = math.cos(alpha), math.sin(alpha) * math.cos(big_a)
        r = math.hypot(p_c, q_c)
        ratio = math.cos(BETA_RAD) / r
        if ratio > 1.0:
            raise ValueError(f"joint angles {qa.tolist()} rad admit no pose (cos beta > {r:.6g})")
        delta = math.atan2(q_c, p_c)
        found = []
        for gamma in (delta - math.acos(ratio), delta + math.acos(ratio)):
            if math.sin(gamma) < SINGULAR_TOL:
                continue
            try:
                s_a, c_a = _half_angle(phi, gamma, alpha)
            except ValueError:
                continue
            if abs(math.atan2(s_a, c_a) - big_a) < 1e-9:
                found.append(gamma)
        if not found:
            raise ValueError(f"joint angles {qa.tolist()} rad admit no pose inside the workspace")
        return np.array([phi, min(found)])

    def jt_terms(self, x: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Y0, Yk) with ``Jᵀ = Y0 + cot α · Yk[0]`` from measured γ and Â = (θ1 − θ2)/2.

        The paper's (44) has the second row's sign reversed for the γ of this model: with
        θ1 = φ + A(γ), θ2 = φ − A(γ) and dA/dγ = −ξ, ∂q/∂x = [[1, −ξ], [1, ξ]], so

        ``Jᵀ = [[1, 1], [cos Â cot γ / sin Â, −cos Â cot γ / sin Â]]
        + [[0, 0], [−1/sin Â, 1/sin Â]] θ_k``.

        Raises:
            ValueError: γ at a pole or sin Â ≈ 0 (the message names the pose), or non-finite q.
        """
        phi, gamma = _pose(x)
        qa = np.asarray(q, dtype=float)
        if qa.shape != (2,) or not np.all(np.isfinite(qa)):
            raise ValueError(f"joint angles q must be 2 finite values in rad; got {qa.tolist()}")
        s_g = math.sin(gamma)
        if abs(s_g) < SINGULAR_TOL:
            raise ValueError(
                f"ARAS-Diamond pose [phi, gamma] = [{phi:.6g}, {gamma:.6g}] rad: gamma is at a "
                f"pole (|sin gamma| = {abs(s_g):.3g} < {SINGULAR_TOL:g})"
            )
        a_hat = 0.5 * (qa[0] - qa[1])
        s_a = math.sin(a_hat)
        if abs(s_a) < SINGULAR_TOL:
            raise ValueError(
                f"ARAS-Diamond at pose [phi, gamma] = [{phi:.6g}, {gamma:.6g}] rad, q = "
                f"{qa.tolist()} rad is singular: sin A = {s_a:.3g} (|sin A| < {SINGULAR_TOL:g})"
            )
        k = math.cos(a_hat) * math.cos(gamma) / (s_g * s_a)
        y0 = np.array([[1.0, 1.0], [k, -k]])
        yk = np.array([[[0.0, 0.0], [-1.0 / s_a, 1.0 / s_a]]])
        return y0, yk

    # --- dynamics -----------------------------------------------------------------
    def mass_matrix(self, x: np.ndarray, params: ParamLike = None) -> np.ndarray:
        """M(x), shape (2, 2), kg·m²/rad² (default params: the true set)."""
        alpha, theta = self._resolve(params)
        kin = _Kin(x, alpha, None)
        inertia, _ = _inertia_matrices(theta)
        bm = _to_link(kin.rot, kin.jw)  # B_i = R_iᵀ J_ωi
        mass = np.einsum("kai,kab,kbj->ij", bm, inertia, bm)
        return 0.5 * (mass + mass.T)  # exactly symmetric, not just to rounding

    def coriolis_matrix(self, x: np.ndarray, xdot: np.ndarray, params: ParamLike = None) -> np.ndarray:
        """C(x, ẋ) of the re-derived (45), shape (2, 2), with Ṁ − 2C skew-symmetric."""
        alpha, theta = self._resolve(params)
        kin = _Kin(x, alpha, _vec2(xdot, "xdot"))
        inertia, _ = _inertia_matrices(theta)
        bm = _to_link(kin.rot, kin.jw)
        pm = _to_link(kin.rot, kin.jw_dot_given())
        w = bm @ _vec2(xdot, "xdot")
        inner = inertia @ pm + _skew(w) @ inertia @ bm
        return np.einsum("kai,kaj->ij", bm, inner)

    def gravity_vector(
        self, x: np.ndarray, params: ParamLike = None, gravity: Sequence[float] | np.ndarray | None = None
    ) -> np.ndarray:
        """G(x) of (45), N·m per rad of [φ, γ] (default gravity: the model's)."""
        alpha, theta = self._resolve(params)
        g = self.gravity if gravity is None else _gravity_vector(gravity)
        kin = _Kin(x, alpha, None)
        _, h = _inertia_matrices(theta)
        bm = _to_link(kin.rot, kin.jw)
        g_link = np.einsum("kai,a->ki", kin.rot, g)
        return np.einsum("kai,ka->i", bm, _cross(g_link, h))

    def kinetic_energy(self, x: np.ndarray, xdot: np.ndarray, params: ParamLike = None) -> float:
        """½ ẋᵀ M(x) ẋ, J."""
        v = _vec2(xdot, "xdot")
        return 0.5 * float(v @ self.mass_matrix(x, params) @ v)

    def potential_energy(self, x: np.ndarray, params: ParamLike = None) -> float:
        """−Σ gᵀ R_i m_i ρ_i, J (zero when every centre of mass is at the RCM's height)."""
        alpha, theta = self._resolve(params)
        kin = _Kin(x, alpha, None)
        _, h = _inertia_matrices(theta)
        return -float(np.einsum("a,kab,kb->", self.gravity, kin.rot, h))

    def dyn_regressor(self, x: np.ndarray, xdot: np.ndarray, xi1: np.ndarray, xi2: np.ndarray) -> np.ndarray:
        """Y_m, shape (2, 38): ``M ξ1 + C(x, ẋ) ξ2 + G + F_v ẋ = Y_m θ_m`` (design α, model g).

        Per link, with the link-frame Jacobian B, P = Rᵀ dJ_ω/dt and g_l = Rᵀ g, the
        columns are ``Bᵀ [g_l]×`` for m_i ρ_i and ``Bᵀ (L(B ξ1 + P ξ2) + (B ẋ)× L(B ξ2))``
        for the inertias, where ``I a = L(a) [Ixx, Ixy, Ixz, Iyy, Iyz, Izz]``; then diag(ẋ).
        Evaluated in float arithmetic (the control loop calls it every tick).

        Raises:
            ValueError: x outside the workspace or wrong shapes / non-finite values.
        """
        phi, gamma = _pose(x)
        v = _vec2(xdot, "xdot")
        s1, s2 = _vec2(xi1, "xi1"), _vec2(xi2, "xi2")
        g = (float(self.gravity[0]), float(self.gravity[1]), float(self.gravity[2]))
        ks = compiled_kernels()
        if ks is not None:
            out = np.empty((2, 38))
            if ks["regressor"](ALPHA_RAD, g[0], g[1], g[2], phi, gamma, float(v[0]), float(v[1]),
                               float(s1[0]), float(s1[1]), float(s2[0]), float(s2[1]), out):
                return out
        return np.array(
            _scalar_regressor(
                ALPHA_RAD,
                g,
                (phi, gamma),
                (float(v[0]), float(v[1])),
                (float(s1[0]), float(s1[1])),
                (float(s2[0]), float(s2[1])),
            )
        )

    def _dyn_regressor_matrix(
        self, x: np.ndarray, xdot: np.ndarray, xi1: np.ndarray, xi2: np.ndarray
    ) -> np.ndarray:
        """:meth:`dyn_regressor` by the numpy link-frame path (a cross-check for the tests)."""
        v = _vec2(xdot, "xdot")
        s1, s2 = _vec2(xi1, "xi1"), _vec2(xi2, "xi2")
        kin = _Kin(x, ALPHA_RAD, v)
        bm = _to_link(kin.rot, kin.jw)
        pm = _to_link(kin.rot, kin.jw_dot_given())
        acc = bm @ s1 + pm @ s2  # link-frame "angular acceleration" terms, (4, 3)
        vel = bm @ s2
        w = bm @ v
        lin = _linear_inertia(acc) + _skew(w) @ _linear_inertia(vel)  # (4, 3, 6)
        g_link = np.einsum("kai,a->ki", kin.rot, self.gravity)
        fm = _skew(g_link)  # G_i = B_iᵀ (g_i × h_i) = B_iᵀ [g_i]× h_i
        y = np.empty((2, 38))
        blocks = np.concatenate((fm, lin), axis=-1)  # (4, 3, 9)
        y[:, :36] = np.einsum("kai,kaj->ikj", bm, blocks).reshape(2, 36)
        y[:, 36:] = np.diag(v)
        return y

    def inverse_dynamics(
        self,
        x: np.ndarray,
        xdot: np.ndarray,
        xddot: np.ndarray,
        *,
        params: ParamLike = "table2",
        gravity: Sequence[float] | np.ndarray | None = None,
    ) -> np.ndarray:
        """Rigid-body joint torques J⁻ᵀ(M ẍ + C ẋ + G), N·m, without friction (design α)."""
        v = _vec2(xdot, "xdot")
        acc = _vec2(xddot, "xddot")
        alpha, theta = self._resolve(params)
        g = self.gravity if gravity is None else _gravity_vector(gravity)
        mass, bias, xi = self._mass_bias(x, v, alpha, theta, g)
        force = mass @ acc + bias
        # Jᵀ = [[1, 1], [−ξ, ξ]]; ξ > 0 inside the workspace
        return np.array([0.5 * (force[0] - force[1] / xi), 0.5 * (force[0] + force[1] / xi)])

    def forward_dynamics(
        self, x: np.ndarray, xdot: np.ndarray, u: np.ndarray, params: ParameterSet
    ) -> np.ndarray:
        """Ẍ (rad/s²) solving ``M Ẍ = Jᵀ(x; θ_k) u − C ẋ − G − F_v ẋ`` with ``params``.

        Evaluated by the scalar kernel of :meth:`accel_function`; the matrices of
        :meth:`mass_matrix` etc. use the independent numpy path (the tests compare them).

        Raises:
            ValueError: x outside the workspace, or wrong shapes / non-finite values.
        """
        phi, gamma = _pose(x)
        v = _vec2(xdot, "xdot")
        torque = _vec2(u, "u")
        accel = self.accel_function(params)
        return np.array(accel(phi, gamma, v[0], v[1], torque[0], torque[1]))

    # --- fast paths for the simulator (optional hooks of sim_backend.plant) ----------
    def accel_function(self, params: ParameterSet) -> Callable[..., tuple[float, float]]:
        """Scalar closure ``(φ, γ, φ̇, γ̇, τ1, τ2) -> (φ̈, γ̈)`` of :meth:`forward_dynamics`.

        Same equations in plain float arithmetic (several times faster than the numpy
        path for 2×2 systems); the parameters are read once here.

        Raises:
            ValueError: bad params here; a pose outside the workspace when called.
        """
        alpha, theta = self._resolve(params)
        fv_phi, fv_gam = (float(v) for v in np.asarray(params.dyn, dtype=float)[36:])
        return _scalar_accel(alpha, theta, fv_phi, fv_gam, self.gravity)

    def advance_function(self, params: ParameterSet) -> Callable[..., tuple[float, ...]] | None:
        """Compiled RK4 integration over several steps, or None without numba.

        ``(steps, h, φ, γ, φ̇, γ̇, τ1, τ2) -> (φ, γ, φ̇, γ̇, θ1, θ2)``: the arithmetic of
        :meth:`sim_backend.plant.Plant._advance2` with :meth:`accel_function` (equal to
        rounding); NaN when a pose leaves the workspace (the plant then reruns the scalar
        path, which raises the error naming the pose). θ1, θ2: the joint angles at the new
        pose as :meth:`actuator_function` gives them, bit for bit (NaN where it raises).
        """
        ks = compiled_kernels()
        if ks is None:
            return None
        alpha, theta = self._resolve(params)
        fv_phi, fv_gam = (float(v) for v in np.asarray(params.dyn, dtype=float)[36:])
        gx, gy, gz = (float(v) for v in self.gravity)
        cst = np.concatenate([[alpha, gx, gy, gz, fv_phi, fv_gam],
                              np.asarray(theta, dtype=float).reshape(36),
                              [math.cos(BETA_RAD), math.cos(alpha), math.sin(alpha)]])
        rk4 = ks["rk4_flat"]

        def advance(steps: int, h: float, x0: float, x1: float, v0: float, v1: float,
                    u1: float, u2: float) -> tuple[float, ...]:
            return rk4(steps, h, x0, x1, v0, v1, u1, u2, cst)  # type: ignore[return-value]

        return advance

    def fast_law(self, law: Any) -> Any:
        """The compiled Theorem-1 / non-adaptive step for ``law`` when numba is there
        (:func:`fast_theorem1`), else ``law``."""
        return fast_theorem1(law)

    def actuator_function(self, params: ParameterSet) -> Callable[[float, float], tuple]:
        """Scalar closure ``(φ, γ) -> (θ1, θ2)`` of :meth:`actuator_positions`."""
        alpha = _alpha_of(params)
        # _half_angle's arithmetic with its constant factors evaluated once (the same
        # values: the encoders read this every cycle); any pose it would refuse goes to
        # _half_angle, which raises the error naming it
        c_be, c_al, s_al = math.cos(BETA_RAD), math.cos(alpha), math.sin(alpha)
        lo, hi = -1.0 - 1e-12, 1.0 + 1e-12

        def ik(phi: float, gamma: float) -> tuple[float, float]:
            s_g = math.sin(gamma)
            if abs(s_g) >= SINGULAR_TOL and 0.0 < gamma < math.pi:
                cos_a = (c_be - math.cos(gamma) * c_al) / (s_g * s_al)
                if lo <= cos_a <= hi:
                    cos_a = min(1.0, max(-1.0, cos_a))
                    sin_a = math.sqrt(1.0 - cos_a * cos_a)
                    if sin_a >= SINGULAR_TOL:
                        big_a = math.atan2(sin_a, cos_a)
                        return phi + big_a, phi - big_a
            sin_a, cos_a = _half_angle(phi, gamma, alpha)  # raises
            big_a = math.atan2(sin_a, cos_a)
            return phi + big_a, phi - big_a

        return ik

    def workspace_box(self, margin: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """Box of allowed poses for the supervisor: φ free, γ ∈ [margin, π/2 − margin] (rad).

        Raises:
            ValueError: margin outside [0, π/4) rad.
        """
        if not 0.0 <= margin < math.pi / 4:
            raise ValueError(f"workspace margin = {margin} rad must be in [0, pi/4)")
        return (-math.inf, margin), (math.inf, math.pi / 2 - margin)

    def bounds(self, params: ParamLike = None, margin_rad: float = BOUNDS_MARGIN_RAD) -> dict:
        """λ_min, λ_max of M and κ_c with ‖C(x, ẋ) y‖ ≤ κ_c ‖ẋ‖ ‖y‖ over trajectory (48).

        Sampled, not proven: a 21 × 21 grid of the box of (48) widened by ``margin_rad``
        on each side (φ ∈ [π/2 − π/9 − m, π/2 + π/9 + m], γ ∈ [π/3 − π/9 − m,
        π/3 + π/9 + m]); κ_c is the largest spectral norm of C(x, ẋ) over the grid and 72
        unit directions of ẋ (C is linear in ẋ).

        Returns:
            dict with lambda_min_M, lambda_max_M (kg·m²), kappa_c (kg·m²), and the grid
            description (phi_range_rad, gamma_range_rad, grid, directions).
        Raises:
            ValueError: margin_rad outside [0, 0.15] rad (the widened box would reach
                the fold at γ = π/2).
        """
        phis, gams = _bounds_grid(margin_rad, 21)
        angles = np.linspace(0.0, math.pi, 72, endpoint=False)  # ±ẋ give the same norm
        dirs = np.stack((np.cos(angles), np.sin(angles)), axis=-1)
        lam_min, lam_max, kappa = math.inf, 0.0, 0.0
        for phi in phis:
            for gam in gams:
                x = np.array([phi, gam])
                ev = np.linalg.eigvalsh(self.mass_matrix(x, params))
                lam_min, lam_max = min(lam_min, ev[0]), max(lam_max, ev[-1])
                c1 = self.coriolis_matrix(x, np.array([1.0, 0.0]), params)
                c2 = self.coriolis_matrix(x, np.array([0.0, 1.0]), params)
                cs = dirs[:, 0, None, None] * c1 + dirs[:, 1, None, None] * c2
                kappa = max(kappa, float(np.max(np.linalg.norm(cs, ord=2, axis=(1, 2)))))
        return {
            "lambda_min_M": float(lam_min),
            "lambda_max_M": float(lam_max),
            "kappa_c": kappa,
            "phi_range_rad": [float(phis[0]), float(phis[-1])],
            "gamma_range_rad": [float(gams[0]), float(gams[-1])],
            "grid": [len(phis), len(gams)],
            "directions": len(angles),
        }

    def model_bounds(self, dyn_lo: np.ndarray, dyn_hi: np.ndarray) -> dict[str, float]:
        """λ_min/λ_max of M, κ_c and the friction range over a box of θ_m, for the checker.

        M and C are linear in the 24 inertia parameters, so for a fixed pose and fixed
        unit vectors the extreme over the box is reached coordinate by coordinate:
        ``λ_min = min_x min_y Σ_j min(lo_j yᵀM_j y, hi_j yᵀM_j y)`` (likewise λ_max), and
        ``κ_c = max_x max_{v,y,z} Σ_j max(lo_j zᵀC_j(v) y, hi_j zᵀC_j(v) y)``, with the
        unit vectors sampled (36 angles for M, 24 each for v, y, z) on an 11 × 11 grid
        of the region of trajectory (48) widened by 5° (see :meth:`bounds`). Sampled, so
        a slight under-estimate of the true extremes; exact for the sampled points.
        About 1 s.

        Args:
            dyn_lo, dyn_hi: lower and upper corners of the θ_m box, shape (38,).
        Returns:
            dict lambda_min_M, lambda_max_M (kg·m²), kappa_c (kg·m²), fv_min, fv_max
            (N·m·s/rad).
        Raises:
            ValueError: wrong shapes, non-finite values or dyn_lo > dyn_hi.
        """
        lo = np.asarray(dyn_lo, dtype=float)
        hi = np.asarray(dyn_hi, dtype=float)
        if lo.shape != (len(DYN_NAMES),) or hi.shape != (len(DYN_NAMES),):
            raise ValueError(
                f"dyn_lo and dyn_hi must have length {len(DYN_NAMES)}; got shapes {lo.shape}, {hi.shape}"
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or np.any(lo > hi):
            bad = [DYN_NAMES[i] for i in np.flatnonzero(~(lo <= hi))]
            raise ValueError(f"dyn_lo must be finite and <= dyn_hi; violated for {bad}")
        cols = np.array([9 * k + j for k in range(4) for j in range(3, 9)])  # inertia columns
        lo_i, hi_i = lo[cols], hi[cols]
        ang = np.linspace(0.0, math.pi, 36, endpoint=False)
        units = np.stack((np.cos(ang), np.sin(ang)), axis=-1)  # (36, 2)
        ang_c = np.linspace(0.0, 2 * math.pi, 24, endpoint=False)  # v, y, z for κ_c
        units_c = np.stack((np.cos(ang_c), np.sin(ang_c)), axis=-1)
        z2 = np.zeros(2)
        eye = np.eye(2)
        lam_min, lam_max, kappa = math.inf, -math.inf, 0.0
        phis, gams = _bounds_grid(BOUNDS_MARGIN_RAD, 11)
        ks = compiled_kernels()
        dyn_regressor: Callable[..., np.ndarray] = self.dyn_regressor
        if ks is not None:
            # the compiled regressor that dyn_regressor calls, with the same floats, minus
            # its argument checks (726 calls: ~6 ms of a run's stability report)
            kern = ks["regressor"]
            g0, g1, g2 = (float(v) for v in self.gravity)

            def _direct(x: np.ndarray, v: np.ndarray, s1: np.ndarray,
                        s2: np.ndarray) -> np.ndarray:
                out = np.empty((2, 38))
                if kern(ALPHA_RAD, g0, g1, g2, float(x[0]), float(x[1]), float(v[0]),
                        float(v[1]), float(s1[0]), float(s1[1]), float(s2[0]), float(s2[1]),
                        out):
                    return out
                return self.dyn_regressor(x, v, s1, s2)  # outside: raises naming the pose

            dyn_regressor = _direct

        for phi in phis:
            for gam in gams:
                x = np.array([phi, gam])
                # M_j[:, k] = column j of Y_m(x, 0, e_k, 0); C_j(e_m)[:, k] from ξ2 = e_k
                mj = np.stack(
                    [dyn_regressor(x, z2, eye[k], z2)[:, cols] for k in range(2)], axis=1
                )  # (2 rows, 2 k, 24)
                quad = np.einsum("ya,akj,yk->yj", units, mj, units)  # yᵀ M_j y, (36, 24)
                lam_min = min(lam_min, float(np.min(np.minimum(lo_i * quad, hi_i * quad).sum(1))))
                lam_max = max(lam_max, float(np.max(np.maximum(lo_i * quad, hi_i * quad).sum(1))))
                cj = np.stack(
                    [
                        np.stack(
                            [dyn_regressor(x, eye[m], z2, eye[k])[:, cols] for k in range(2)],
                            axis=1,
                        )
                        for m in range(2)
                    ]
                )  # (2 m, 2 rows, 2 k, 24)
                if ks is not None:  # the same extremes by compiled loops (equal to ~1e-15)
                    k_p = ks["kappa"](np.ascontiguousarray(cj), lo_i, hi_i, units_c)
                    kappa = max(kappa, float(k_p))  # type: ignore[arg-type]
                    continue
                # zᵀ C_j(v) y over every (v, z, y) triple of sampled unit vectors
                cv = np.tensordot(units_c, cj, axes=(1, 0))  # (v, rows a, k, j)
                cvz = np.einsum("za,vakj->vzkj", units_c, cv)
                tri = np.einsum("yk,vzkj->vzyj", units_c, cvz)
                best = np.maximum(lo_i * tri, hi_i * tri).sum(-1)
                kappa = max(kappa, float(np.max(np.abs(best))))
        return {
            "lambda_min_M": lam_min,
            "lambda_max_M": lam_max,
            "kappa_c": kappa,
            "fv_min": float(np.min(lo[36:])),
            "fv_max": float(np.max(hi[36:])),
        }

    # --- helpers ----------------------------------------------------------------------
    @staticmethod
    def _mass_bias(
        x: np.ndarray, v: np.ndarray, alpha: float, theta: np.ndarray, g: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """(M, C ẋ + G, ξ) at (x, ẋ) for rigid parameters ``theta`` and gravity ``g``."""
        kin = _Kin(x, alpha, v)
        inertia, h = _inertia_matrices(theta)
        bm = _to_link(kin.rot, kin.jw)
        pm = _to_link(kin.rot, kin.jw_dot_given())
        w = bm @ v
        mass = np.einsum("kai,kab,kbj->ij", bm, inertia, bm)
        mass = 0.5 * (mass + mass.T)
        iw = np.einsum("kab,kb->ka", inertia, w)
        inner = np.einsum("kab,kb->ka", inertia, pm @ v) + _cross(w, iw)
        g_link = np.einsum("kai,a->ki", kin.rot, g)
        inner += _cross(g_link, h)  # G_i = B_iᵀ (g_i × h_i)
        return mass, np.einsum("kai,ka->i", bm, inner), kin.xi

    @staticmethod
    def _resolve(params: ParamLike) -> tuple[float, np.ndarray]:
        """(α, 36 rigid parameters) from a ParameterSet, a set name, or a 36/38-vector."""
        if params is None:
            params = "published"
        if isinstance(params, str):
            return ALPHA_RAD, rigid_parameters(params)
        if isinstance(params, ParameterSet):
            dyn = np.asarray(params.dyn, dtype=float)
            if dyn.shape != (len(DYN_NAMES),):
                raise ValueError(
                    f"ARAS-Diamond dynamic parameters must have length {len(DYN_NAMES)} "
                    f"(36 rigid-body + 2 friction); got shape {dyn.shape}"
                )
            if not np.all(np.isfinite(dyn)):
                raise ValueError("ARAS-Diamond dynamic parameters contain a non-finite value")
            return _alpha_of(params), dyn[:N_RIGID]
        vec = np.asarray(params, dtype=float)
        if vec.shape not in ((N_RIGID,), (len(DYN_NAMES),)):
            raise ValueError(
                f"ARAS-Diamond params vector must have length {N_RIGID} (rigid-body (46)-(47)) "
                f"or {len(DYN_NAMES)} (with friction); got shape {vec.shape}"
            )
        if not np.all(np.isfinite(vec)):
            raise ValueError("ARAS-Diamond params vector contains a non-finite value")
        return ALPHA_RAD, vec[:N_RIGID]


ParamLike = ParameterSet | str | np.ndarray | Sequence[float] | None


def _bounds_grid(margin_rad: float, count: int) -> tuple[np.ndarray, np.ndarray]:
    """φ and γ samples (rad) over the box of trajectory (48) widened by ``margin_rad``."""
    if not 0.0 <= margin_rad <= 0.15:
        raise ValueError(
            f"margin_rad = {margin_rad} rad must be in [0, 0.15] (the region of (48) ends "
            f"at gamma = 4 pi/9; 0.15 rad more stays 0.02 rad short of the fold at pi/2)"
        )
    off = TRAJECTORY_48["offset_rad"]
    amp = TRAJECTORY_48["amplitude_rad"]
    phis = np.linspace(off[0] - amp[0] - margin_rad, off[0] + amp[0] + margin_rad, count)
    gams = np.linspace(off[1] - amp[1] - margin_rad, off[1] + amp[1] + margin_rad, count)
    return phis, gams


def _alpha_of(params: ParameterSet) -> float:
    """α = arccot(θ_k) in (0, π/2) from a parameter set, or ValueError."""
    kin = np.asarray(params.kin, dtype=float)
    if kin.shape != (1,) or not math.isfinite(kin[0]) or kin[0] <= 0.0:
        raise ValueError(
            f"ARAS-Diamond kinematic parameters must be [cot alpha] with cot alpha > 0; got {kin.tolist()}"
        )
    return math.atan2(1.0, float(kin[0]))


def _vec2(v: np.ndarray | Sequence[float], what: str) -> np.ndarray:
    arr = np.asarray(v, dtype=float)
    if arr.shape != (2,):
        raise ValueError(f"{what} must have shape (2,); got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} = {arr.tolist()} is not finite")
    return arr


def _gravity_vector(g: Sequence[float] | np.ndarray | None) -> np.ndarray:
    arr = np.asarray(GRAVITY_DEFAULT if g is None else g, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"gravity must be a finite base-frame 3-vector in m/s²; got {arr.tolist()}")
    return arr


_DEFAULT_MODEL = ArasDiamond()


def inverse_dynamics(
    x: np.ndarray | Sequence[float],
    xdot: np.ndarray | Sequence[float],
    xddot: np.ndarray | Sequence[float],
    *,
    params: str | np.ndarray | Sequence[float] | None = None,
    gravity: Sequence[float] | np.ndarray | None = None,
) -> np.ndarray:
    """Rigid-body joint torques [τ1, τ2] (N·m) of ARAS-Diamond, J⁻ᵀ(M ẍ + C ẋ + G).

    Friction is not included.

    Args:
        x: pose [φ, γ], rad. xdot: rad/s. xddot: rad/s².
        params: a 36-vector in the (46)–(47) order, or ``"table2"`` (default) or
            ``"published"``.
        gravity: base-frame gravity, m/s² (default [0, -9.81, 0]).
    Raises:
        ValueError: a pose outside the workspace (no real A, γ at a pole, sin A = 0),
            a params vector of the wrong length (36 expected), an unknown set name,
            or a wrong-shaped / non-finite argument.
    """
    if params is None:
        params = "table2"
    if not isinstance(params, str):
        vec = np.asarray(params, dtype=float)
        if vec.shape != (N_RIGID,):
            raise ValueError(
                f"params must be a vector of length {N_RIGID} in the (46)-(47) order "
                f"or one of {list(_PARAM_SETS)}; got shape {vec.shape}"
            )
        params = vec
    return _DEFAULT_MODEL.inverse_dynamics(
        np.asarray(x, dtype=float),
        np.asarray(xdot, dtype=float),
        np.asarray(xddot, dtype=float),
        params=params,
        gravity=gravity,
    )


# --- compiled kernels (numba, optional) -------------------------------------------------
# The same equations as _scalar_links / _scalar_accel / _scalar_regressor, written over
# flat float arrays so that numba can compile them; the operations are in the same order,
# so the compiled results equal the scalar ones to rounding (tests: 1e-12). Without numba
# (or with PARADAPT_NO_NUMBA=1) the scalar functions above are used. A pose outside the
# workspace makes a kernel return NaN; the caller then reruns the scalar path, which
# raises the ValueError naming the pose.


def _k_links(alpha: float, phi: float, gamma: float, v_phi: float, v_g: float,
             bb: np.ndarray, pp: np.ndarray, rt: np.ndarray) -> float:
    """Fill B (4, 6), P (4, 6), Rᵀ (4, 9) of :func:`_scalar_links`; return ξ (NaN outside)."""
    s_g = math.sin(gamma)
    if abs(s_g) < SINGULAR_TOL or not 0.0 < gamma < math.pi:
        return math.nan
    cos_a = (math.cos(BETA_RAD) - math.cos(gamma) * math.cos(alpha)) / (s_g * math.sin(alpha))
    if not -1.0 - 1e-12 <= cos_a <= 1.0 + 1e-12:
        return math.nan
    cos_a = min(1.0, max(-1.0, cos_a))
    sin_a = math.sqrt(1.0 - cos_a * cos_a)
    if sin_a < SINGULAR_TOL:
        return math.nan
    s_al, c_al = math.sin(alpha), math.cos(alpha)
    c_be, s_be = math.cos(BETA_RAD), math.sin(BETA_RAD)
    inv = 1.0 / (s_be * s_be)
    s_g, c_g, s_p, c_p = math.sin(gamma), math.cos(gamma), math.sin(phi), math.cos(phi)
    cot_g = c_g / s_g
    xi = (c_al / s_al - cos_a * cot_g) / sin_a
    a_dot = -xi * v_g
    xi_dot = (sin_a * a_dot * cot_g + cos_a * v_g / (s_g * s_g) - xi * cos_a * a_dot) / sin_a
    big_a = math.atan2(sin_a, cos_a)
    th1, th2 = phi + big_a, phi - big_a
    s1, c1, s2, c2 = math.sin(th1), math.cos(th1), math.sin(th2), math.cos(th2)
    th2_dot, th1_dot = v_phi - a_dot, v_phi + a_dot
    d0, d1, d2 = s_g * c_p, s_g * s_p, c_g
    dp0, dp1, dp2 = -s_g * s_p, s_g * c_p, 0.0
    dg0, dg1, dg2 = c_g * c_p, c_g * s_p, -s_g
    dd0 = dp0 * v_phi + dg0 * v_g
    dd1 = dp1 * v_phi + dg1 * v_g
    dd2 = dp2 * v_phi + dg2 * v_g
    dpd0 = -s_g * c_p * v_phi - c_g * s_p * v_g
    dpd1 = -s_g * s_p * v_phi + c_g * c_p * v_g
    dpd2 = 0.0
    dgd0 = -c_g * s_p * v_phi - s_g * c_p * v_g
    dgd1 = c_g * c_p * v_phi - s_g * s_p * v_g
    dgd2 = -c_g * v_g
    s_ad = c_al - c_g * c_be
    s_ad_dot = c_be * s_g * v_g
    for k in range(2):
        sgn, cth, sth = (1.0, c2, s2) if k == 0 else (-1.0, c1, s1)
        for j in range(4):
            bb[k, j] = 0.0
            pp[k, j] = 0.0
        bb[k, 4] = 1.0
        bb[k, 5] = sgn * xi
        pp[k, 4] = 0.0
        pp[k, 5] = sgn * xi_dot
        rt[k, 0], rt[k, 1], rt[k, 2] = cth, sth, 0.0
        rt[k, 3], rt[k, 4], rt[k, 5] = -sth, cth, 0.0
        rt[k, 6], rt[k, 7], rt[k, 8] = 0.0, 0.0, 1.0
    for k in range(2):
        sgn, cth, sth, th_dot = (1.0, c2, s2, th2_dot) if k == 0 else (-1.0, c1, s1, th1_dot)
        p0, p1, p2 = s_al * cth, s_al * sth, c_al
        pd0, pd1, pd2 = -s_al * sth * th_dot, s_al * cth * th_dot, 0.0
        r1, rd1 = sgn * xi, sgn * xi_dot
        n0, n1, n2 = p1 * d2 - p2 * d1, p2 * d0 - p0 * d2, p0 * d1 - p1 * d0
        lam0 = (n0 * dp0 + n1 * dp1 + n2 * dp2 - s_ad) * inv
        lam1 = (n0 * dg0 + n1 * dg1 + n2 * dg2 - s_ad * r1) * inv
        a0, a1, a2 = pd1 * d2 - pd2 * d1, pd2 * d0 - pd0 * d2, pd0 * d1 - pd1 * d0
        b0, b1, b2 = p1 * dd2 - p2 * dd1, p2 * dd0 - p0 * dd2, p0 * dd1 - p1 * dd0
        nd0, nd1, nd2 = a0 + b0, a1 + b1, a2 + b2
        ld0 = (nd0 * dp0 + nd1 * dp1 + nd2 * dp2 + (n0 * dpd0 + n1 * dpd1 + n2 * dpd2)
               - s_ad_dot) * inv
        ld1 = (nd0 * dg0 + nd1 * dg1 + nd2 * dg2 + (n0 * dgd0 + n1 * dgd1 + n2 * dgd2)
               - s_ad_dot * r1 - s_ad * rd1) * inv
        nn = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        e20, e21, e22 = n0 * nn, n1 * nn, n2 * nn
        e10, e11, e12 = e21 * p2 - e22 * p1, e22 * p0 - e20 * p2, e20 * p1 - e21 * p0
        e1pd = e10 * pd0 + e11 * pd1 + e12 * pd2
        e2pd = e20 * pd0 + e21 * pd1 + e22 * pd2
        i = k + 2
        bb[i, 0], bb[i, 1], bb[i, 2] = e12, e12 * r1, e22
        bb[i, 3], bb[i, 4], bb[i, 5] = e22 * r1, p2 + lam0, p2 * r1 + lam1
        pp[i, 0], pp[i, 1] = e1pd * lam0, e12 * rd1 + e1pd * lam1
        pp[i, 2], pp[i, 3] = e2pd * lam0, e22 * rd1 + e2pd * lam1
        pp[i, 4], pp[i, 5] = ld0, p2 * rd1 + ld1
        rt[i, 0], rt[i, 1], rt[i, 2] = e10, e11, e12
        rt[i, 3], rt[i, 4], rt[i, 5] = e20, e21, e22
        rt[i, 6], rt[i, 7], rt[i, 8] = p0, p1, p2
    return xi


def _k_accel(alpha: float, prm: np.ndarray, gx: float, gy: float, gz: float, fv_phi: float,
             fv_gam: float, phi: float, gamma: float, v_phi: float, v_g: float, tau1: float,
             tau2: float, bb: np.ndarray, pp: np.ndarray, rt: np.ndarray) -> tuple[float, float]:
    """(φ̈, γ̈) of :func:`_scalar_accel` (NaN outside the workspace)."""
    xi = _k_links(alpha, phi, gamma, v_phi, v_g, bb, pp, rt)
    if xi != xi:
        return math.nan, math.nan
    m00 = m01 = m11 = f0 = f1 = 0.0
    for k in range(4):
        b00, b01, b10, b11, b20, b21 = bb[k, 0], bb[k, 1], bb[k, 2], bb[k, 3], bb[k, 4], bb[k, 5]
        hx, hy, hz = prm[k, 0], prm[k, 1], prm[k, 2]
        ixx, ixy, ixz, iyy, iyz, izz = prm[k, 3], prm[k, 4], prm[k, 5], prm[k, 6], prm[k, 7], prm[k, 8]
        pv0 = pp[k, 0] * v_phi + pp[k, 1] * v_g
        pv1 = pp[k, 2] * v_phi + pp[k, 3] * v_g
        pv2 = pp[k, 4] * v_phi + pp[k, 5] * v_g
        w0 = b00 * v_phi + b01 * v_g
        w1 = b10 * v_phi + b11 * v_g
        w2 = b20 * v_phi + b21 * v_g
        ib00 = ixx * b00 + ixy * b10 + ixz * b20
        ib10 = ixy * b00 + iyy * b10 + iyz * b20
        ib20 = ixz * b00 + iyz * b10 + izz * b20
        ib01 = ixx * b01 + ixy * b11 + ixz * b21
        ib11 = ixy * b01 + iyy * b11 + iyz * b21
        ib21 = ixz * b01 + iyz * b11 + izz * b21
        m00 += b00 * ib00 + b10 * ib10 + b20 * ib20
        m01 += b00 * ib01 + b10 * ib11 + b20 * ib21
        m11 += b01 * ib01 + b11 * ib11 + b21 * ib21
        iw0 = ixx * w0 + ixy * w1 + ixz * w2
        iw1 = ixy * w0 + iyy * w1 + iyz * w2
        iw2 = ixz * w0 + iyz * w1 + izz * w2
        gl0 = rt[k, 0] * gx + rt[k, 1] * gy + rt[k, 2] * gz
        gl1 = rt[k, 3] * gx + rt[k, 4] * gy + rt[k, 5] * gz
        gl2 = rt[k, 6] * gx + rt[k, 7] * gy + rt[k, 8] * gz
        in0 = ixx * pv0 + ixy * pv1 + ixz * pv2 + w1 * iw2 - w2 * iw1 + gl1 * hz - gl2 * hy
        in1 = ixy * pv0 + iyy * pv1 + iyz * pv2 + w2 * iw0 - w0 * iw2 + gl2 * hx - gl0 * hz
        in2 = ixz * pv0 + iyz * pv1 + izz * pv2 + w0 * iw1 - w1 * iw0 + gl0 * hy - gl1 * hx
        f0 += b00 * in0 + b10 * in1 + b20 * in2
        f1 += b01 * in0 + b11 * in1 + b21 * in2
    rhs0 = tau1 + tau2 - f0 - fv_phi * v_phi
    rhs1 = xi * (tau2 - tau1) - f1 - fv_gam * v_g
    det = m00 * m11 - m01 * m01
    return (m11 * rhs0 - m01 * rhs1) / det, (m00 * rhs1 - m01 * rhs0) / det


def _k_rk4(steps: int, h: float, x0: float, x1: float, v0: float, v1: float, u1: float,
           u2: float, alpha: float, prm: np.ndarray, gx: float, gy: float, gz: float,
           fv_phi: float, fv_gam: float) -> tuple[float, float, float, float]:
    """``steps`` RK4 steps of :meth:`sim_backend.plant.Plant._advance2` in one call."""
    bb = np.empty((4, 6))
    pp = np.empty((4, 6))
    rt = np.empty((4, 9))
    hh = 0.5 * h
    h6 = h / 6.0
    for _ in range(steps):
        a0, a1 = _k_accel(alpha, prm, gx, gy, gz, fv_phi, fv_gam, x0, x1, v0, v1, u1, u2, bb, pp, rt)
        b0, b1 = _k_accel(alpha, prm, gx, gy, gz, fv_phi, fv_gam, x0 + hh * v0, x1 + hh * v1,
                          v0 + hh * a0, v1 + hh * a1, u1, u2, bb, pp, rt)
        w0, w1 = v0 + hh * a0, v1 + hh * a1
        c0, c1 = _k_accel(alpha, prm, gx, gy, gz, fv_phi, fv_gam, x0 + hh * w0, x1 + hh * w1,
                          v0 + hh * b0, v1 + hh * b1, u1, u2, bb, pp, rt)
        y0, y1 = v0 + hh * b0, v1 + hh * b1
        z0, z1 = v0 + h * c0, v1 + h * c1
        d0, d1 = _k_accel(alpha, prm, gx, gy, gz, fv_phi, fv_gam, x0 + h * y0, x1 + h * y1,
                          z0, z1, u1, u2, bb, pp, rt)
        x0 += h6 * (v0 + 2.0 * w0 + 2.0 * y0 + z0)
        x1 += h6 * (v1 + 2.0 * w1 + 2.0 * y1 + z1)
        v0 += h6 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
        v1 += h6 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    return x0, x1, v0, v1


def _k_ik(phi: float, gamma: float, c_be: float, c_al: float,
          s_al: float) -> tuple[float, float]:
    """(θ1, θ2) of :meth:`ArasDiamond.actuator_function`'s closure, the same operations
    (NaN, NaN where that closure raises)."""
    s_g = math.sin(gamma)
    if abs(s_g) >= SINGULAR_TOL and 0.0 < gamma < math.pi:
        cos_a = (c_be - math.cos(gamma) * c_al) / (s_g * s_al)
        if -1.0 - 1e-12 <= cos_a <= 1.0 + 1e-12:
            cos_a = min(1.0, max(-1.0, cos_a))
            sin_a = math.sqrt(1.0 - cos_a * cos_a)
            if sin_a >= SINGULAR_TOL:
                big_a = math.atan2(sin_a, cos_a)
                return phi + big_a, phi - big_a
    return math.nan, math.nan


def _k_rk4_flat(steps: int, h: float, x0: float, x1: float, v0: float, v1: float, u1: float,
                u2: float, cst: np.ndarray) -> tuple[float, float, float, float, float, float]:
    """:func:`_k_rk4` with the state and efforts as scalars and the constants in one array
    ``cst`` = [α, gx, gy, gz, fv_φ, fv_γ, θ (36: 4 links × 9), cos β, cos α, sin α]: the
    fewest conversions a compiled call can make here (scalars cost less to pass than an
    array written first). Returns (φ, γ, φ̇, γ̇) and the joint angles (θ1, θ2) at the new
    pose (:func:`_k_ik`), which the encoders read next."""
    prm = cst[6:42].reshape((4, 9))
    p0, p1, w0, w1 = _k_rk4(steps, h, x0, x1, v0, v1, u1, u2, cst[0], prm, cst[1], cst[2],
                            cst[3], cst[4], cst[5])
    q0, q1 = _k_ik(p0, p1, cst[42], cst[43], cst[44])
    return p0, p1, w0, w1, q0, q1


def _k_regressor(alpha: float, gx: float, gy: float, gz: float, phi: float, gamma: float,
                 v0: float, v1: float, s10: float, s11: float, s20: float, s21: float,
                 out: np.ndarray) -> bool:
    """Fill ``out`` (2, 38) with Y_m of :func:`_scalar_regressor`; False outside."""
    bb = np.empty((4, 6))
    pm = np.empty((4, 6))
    rt = np.empty((4, 9))
    xi = _k_links(alpha, phi, gamma, v0, v1, bb, pm, rt)
    if xi != xi:
        return False
    cols = np.empty((9, 3))
    for k in range(4):
        b00, b01, b10, b11, b20, b21 = bb[k, 0], bb[k, 1], bb[k, 2], bb[k, 3], bb[k, 4], bb[k, 5]
        a0 = b00 * s10 + b01 * s11 + pm[k, 0] * s20 + pm[k, 1] * s21
        a1 = b10 * s10 + b11 * s11 + pm[k, 2] * s20 + pm[k, 3] * s21
        a2 = b20 * s10 + b21 * s11 + pm[k, 4] * s20 + pm[k, 5] * s21
        u0 = b00 * s20 + b01 * s21
        u1 = b10 * s20 + b11 * s21
        u2 = b20 * s20 + b21 * s21
        w0 = b00 * v0 + b01 * v1
        w1 = b10 * v0 + b11 * v1
        w2 = b20 * v0 + b21 * v1
        gl0 = rt[k, 0] * gx + rt[k, 1] * gy + rt[k, 2] * gz
        gl1 = rt[k, 3] * gx + rt[k, 4] * gy + rt[k, 5] * gz
        gl2 = rt[k, 6] * gx + rt[k, 7] * gy + rt[k, 8] * gz
        cols[0, 0], cols[0, 1], cols[0, 2] = 0.0, gl2, -gl1
        cols[1, 0], cols[1, 1], cols[1, 2] = -gl2, 0.0, gl0
        cols[2, 0], cols[2, 1], cols[2, 2] = gl1, -gl0, 0.0
        cols[3, 0], cols[3, 1], cols[3, 2] = a0, w2 * u0, -w1 * u0
        cols[4, 0], cols[4, 1], cols[4, 2] = a1 - w2 * u0, a0 + w2 * u1, w0 * u0 - w1 * u1
        cols[5, 0], cols[5, 1], cols[5, 2] = a2 + w1 * u0, -w0 * u0 + w2 * u2, a0 - w1 * u2
        cols[6, 0], cols[6, 1], cols[6, 2] = -w2 * u1, a1, w0 * u1
        cols[7, 0], cols[7, 1], cols[7, 2] = w1 * u1 - w2 * u2, a2 - w0 * u1, a1 + w0 * u2
        cols[8, 0], cols[8, 1], cols[8, 2] = w1 * u2, -w0 * u2, a2
        for j in range(9):
            c0, c1, c2 = cols[j, 0], cols[j, 1], cols[j, 2]
            out[0, 9 * k + j] = b00 * c0 + b10 * c1 + b20 * c2
            out[1, 9 * k + j] = b01 * c0 + b11 * c1 + b21 * c2
    out[0, 36], out[0, 37] = v0, 0.0
    out[1, 36], out[1, 37] = 0.0, v1
    return True


def _k_kappa(cj: np.ndarray, lo_i: np.ndarray, hi_i: np.ndarray, units: np.ndarray) -> float:
    """max over (v, z, y) of |Σ_j max(lo_j t, hi_j t)|, t = zᵀ C_j(v) y, as in
    :meth:`ArasDiamond.model_bounds` (its einsum path, without the 4-D temporaries).

    The sums for every y of one (v, z) are accumulated side by side, j outermost: each
    sum still adds its terms in j order (the same bits as a sum per y), and the y loop
    has no dependence between iterations, so the compiler runs it in SIMD lanes (the
    stability report of a Diamond run: 35 → 15 ms, 2.3× faster)."""
    nu_, nj = units.shape[0], cj.shape[3]
    cvz = np.empty((2, nj))
    uy0 = np.ascontiguousarray(units[:, 0])
    uy1 = np.ascontiguousarray(units[:, 1])
    tot = np.empty(nu_)
    best = 0.0
    for v in range(nu_):
        for z in range(nu_):
            for k in range(2):
                for j in range(nj):
                    acc = 0.0
                    for a in range(2):
                        cv = units[v, 0] * cj[0, a, k, j] + units[v, 1] * cj[1, a, k, j]
                        acc += units[z, a] * cv
                    cvz[k, j] = acc
            tot[:] = 0.0
            for j in range(nj):
                c0, c1, lo, hi = cvz[0, j], cvz[1, j], lo_i[j], hi_i[j]
                for y in range(nu_):
                    t = uy0[y] * c0 + uy1[y] * c1
                    p1, p2 = lo * t, hi * t
                    tot[y] += p1 if p1 > p2 else p2
            for y in range(nu_):
                if abs(tot[y]) > best:
                    best = abs(tot[y])
    return best


def _build_kernels(jit: Any) -> dict[str, Callable[..., object]]:
    links = jit(_k_links)
    g: dict[str, Any] = {"_k_links": links, "condition_guard": jit(condition_guard)}
    accel = jit(rebind(_k_accel, g))
    g["_k_accel"] = accel
    regressor = jit(rebind(_k_regressor, g))
    g["_k_regressor"] = regressor
    theorem1 = jit(rebind(_k_theorem1, g))
    g["_k_theorem1"] = theorem1
    rk4 = jit(rebind(_k_rk4, g))
    g["_k_rk4"] = rk4
    ik = jit(_k_ik)
    g["_k_ik"] = ik
    return {"links": links, "accel": accel, "rk4": rk4,
            "ik": ik,
            "rk4_flat": jit(rebind(_k_rk4_flat, g)),
            "regressor": regressor, "theorem1": theorem1,
            "theorem1_packed": jit(rebind(_k_theorem1_packed, g)),
            "kappa": jit(_k_kappa)}


_KERNELS = LazyKernels(_build_kernels)


def use_compiled(enabled: bool) -> bool:
    """Switch the compiled kernels on or off for what is built from now on (benchmarks
    compare both in one process); returns the previous setting."""
    return bool(_KERNELS.use(enabled))


def compiled_kernels() -> dict[str, Callable[..., object]] | None:
    """The numba-compiled kernels (``rk4``, ``regressor``), or None without numba or with
    the environment variable PARADAPT_NO_NUMBA=1. Compiled on first use and cached on disk
    by numba (``cache=True``: later processes load them in milliseconds)."""
    kernels: dict[str, Callable[..., object]] | None = _KERNELS.get()
    return kernels


def _k_theorem1(x0: float, x1: float, q0: float, q1: float, r0: float, r1: float, rd0: float,
                rd1: float, rdd0: float, rdd1: float, qc0: float, qc1: float, thk: np.ndarray,
                thm: np.ndarray, k1: np.ndarray, k2: np.ndarray, delta: float, rho: float,
                coef_a: float, coef_b: float, gam_m: np.ndarray, gam_k: np.ndarray,
                box: np.ndarray, lim: np.ndarray, dt: float, adaptive: bool, gx: float, gy: float,
                gz: float, ym: np.ndarray, out: np.ndarray, max_cond: float,
                freeze: bool) -> bool:
    """One step of :class:`control.laws.Theorem1` for this robot (m = n = 2), fused.

    Same operations as the generic step (jt_terms, dyn_regressor(x, Ẋ_d, Ẍ_d, Ẋ_d),
    w = Y_m θ̂_m − K1 ν − K2 X̃, u = Ĵᵀ⁻¹ w, saturation, the adaptation with projection);
    the 2×2 solve by Cramer's rule. ``thk``/``thm`` are updated in place, except when
    cond(Ĵᵀ) > ``max_cond`` or (``freeze``) a command was clipped, as
    :meth:`control.laws.Law._hold` and the conditioning guard of ``Law._effort`` do;
    ``out`` = [u0, u1, ν0, ν1, nsat, qc0⁺, qc1⁺, cond(Ĵᵀ)] (the guard is
    :func:`control.guard.condition_guard`, compiled). False (nothing changed) at a
    singular pose: the caller then runs the generic step, which raises naming the pose.
    """
    s_g = math.sin(x1)
    if abs(s_g) < SINGULAR_TOL:
        return False
    a_hat = 0.5 * (q0 - q1)
    s_a = math.sin(a_hat)
    if abs(s_a) < SINGULAR_TOL:
        return False
    if not _k_regressor(ALPHA_RAD, gx, gy, gz, x0, x1, rd0, rd1, rdd0, rdd1, rd0, rd1, ym):
        return False
    e0, e1 = x0 - r0, x1 - r1
    nu0, nu1 = qc0 + delta * e0, qc1 + delta * e1
    kk = math.cos(a_hat) * math.cos(x1) / (s_g * s_a)
    yk10, yk11 = -1.0 / s_a, 1.0 / s_a
    th = thk[0]
    j00, j01 = 1.0, 1.0
    j10, j11 = kk + th * yk10, -kk + th * yk11
    w0 = 0.0
    w1 = 0.0
    for i in range(ym.shape[1]):
        w0 += ym[0, i] * thm[i]
        w1 += ym[1, i] * thm[i]
    w0 = w0 - k1[0] * nu0 - k2[0] * e0
    w1 = w1 - k1[1] * nu1 - k2[1] * e1
    det = j00 * j11 - j01 * j10
    # cond of the 2×2 Ĵᵀ in closed form: σ_max² / |det| (σ_max σ_min = |det|)
    tr = j00 * j00 + j01 * j01 + j10 * j10 + j11 * j11
    disc = tr * tr - 4.0 * det * det
    cond, invert = condition_guard(
        math.inf if det == 0.0 else 0.5 * (tr + math.sqrt(max(disc, 0.0))) / abs(det), max_cond)
    if not invert:  # the law forms no inverse (the caller commands the safe effort)
        out[0], out[1], out[2], out[3] = 0.0, 0.0, nu0, nu1
        out[4] = 0
        out[5], out[6] = coef_a * qc0 + coef_b * e0, coef_a * qc1 + coef_b * e1
        out[7] = cond
        return True
    u0 = (j11 * w0 - j01 * w1) / det
    u1 = (j00 * w1 - j10 * w0) / det
    nsat = 0
    if not u0 >= lim[0]:
        u0 = lim[0]
        nsat += 1
    elif u0 > lim[2]:
        u0 = lim[2]
        nsat += 1
    if not u1 >= lim[1]:
        u1 = lim[1]
        nsat += 1
    elif u1 > lim[3]:
        u1 = lim[3]
        nsat += 1
    if adaptive and not (freeze and nsat > 0):
        s0 = nu0 + rho * math.tanh(e0)
        s1 = nu1 + rho * math.tanh(e1)
        c = -1.0 * dt
        for i in range(thm.shape[0]):
            v = thm[i] + c * gam_m[i] * (ym[0, i] * s0 + ym[1, i] * s1)
            thm[i] = min(max(v, box[2, i]), box[3, i])
        v = th + dt * gam_k[0] * (s1 * (yk10 * u0 + yk11 * u1))
        thk[0] = min(max(v, box[0, 0]), box[1, 0])
    out[0], out[1], out[2], out[3] = u0, u1, nu0, nu1
    out[4] = nsat
    out[5], out[6] = coef_a * qc0 + coef_b * e0, coef_a * qc1 + coef_b * e1
    out[7] = cond
    return True


def _k_theorem1_packed(io: np.ndarray, par: np.ndarray, thk: np.ndarray, thm: np.ndarray,
                       ym: np.ndarray, out: np.ndarray) -> bool:
    """:func:`_k_theorem1` with its scalars in ``io`` and its constant arrays in ``par``:
    a compiled call costs ~0.1–0.3 µs per argument to convert, and the 33 arguments were
    most of the step's time. ``io`` = [x0, x1, q0, q1, r0, r1, rd0, rd1, rdd0, rdd1, qc0,
    qc1, δ, ρ, coef_a, coef_b, dt, adaptive, gx, gy, gz, max_cond, freeze];
    ``par`` = [K1 (2), K2 (2), γ_k (1), limits lo/hi (4), Γ (nm), box (4 × nm)]."""
    nm = thm.shape[0]
    box = par[9 + nm:9 + 5 * nm].reshape((4, nm))
    return _k_theorem1(io[0], io[1], io[2], io[3], io[4], io[5], io[6], io[7], io[8], io[9],
                       io[10], io[11], thk, thm, par[0:2], par[2:4], io[12], io[13], io[14],
                       io[15], par[9:9 + nm], par[4:5], box, par[5:9], io[16], io[17] != 0.0,
                       io[18], io[19], io[20], ym, out, io[21], io[22] != 0.0)


def fast_theorem1(law: Any) -> Any:
    """A compiled equivalent of ``law`` when it is the generic Theorem-1 (or non-adaptive)
    step for this robot and numba is available; else ``law`` itself. The result equals
    the generic step's to rounding (tests hold the closed loop equal to 1e-9)."""
    from control.laws import Nominal, Theorem1

    ks = compiled_kernels()
    if ks is None or type(law) not in (Theorem1, Nominal) or law.robot.name != "diamond":
        return law
    if law.adapt.leakage_per_s > 0.0 or law.adapt.identify is not None:
        return law  # the σ-modification and the start-up identification: the generic step
    cls = _theorem1_class()
    fast = cls.__new__(cls)
    fast.__dict__.update(law.__dict__)
    fast._setup(ks)
    return fast


_T1_CLASS: Any = None


def _theorem1_class() -> Any:
    global _T1_CLASS
    if _T1_CLASS is not None:
        return _T1_CLASS
    from control.laws import LawState, Theorem1
    from control.types import Command

    class DiamondTheorem1(Theorem1):
        """:class:`control.laws.Theorem1` (or the non-adaptive law) with the step fused in
        one compiled call (:func:`_k_theorem1`)."""

        def _setup(self, ks: dict[str, Any]) -> None:
            self._kernel = ks["theorem1_packed"]
            g = self.gains
            self._k1 = np.asarray(g.K1, dtype=float)
            self._k2 = np.asarray(g.K2, dtype=float)
            self._gm = np.asarray(g.Gamma, dtype=float)
            self._gk = np.asarray(g.gamma_k, dtype=float)
            nm = len(self._gm)
            box = np.zeros((4, nm))
            box[0, :1], box[1, :1] = self.box_k[0], self.box_k[1]
            box[2], box[3] = self.box_m[0], self.box_m[1]
            self._box = box
            c = self.effort
            self._lim = np.array([*c.limit_lo, *c.limit_hi], dtype=float)
            self._grav = tuple(float(v) for v in self.robot.gravity)  # type: ignore[attr-defined]
            self._ym = np.empty((2, nm))
            self._out = np.empty(8)
            # the constant arrays in one (see _k_theorem1_packed), the scalars in another
            self._par = np.concatenate([self._k1, self._k2, self._gk, self._lim, self._gm,
                                        box.ravel()])
            self._io = np.empty(23)
            self._freeze = self.adapt.on_saturation == "freeze"
            self._last: Any = None
            self._arrays: Any = None

        def update(self, t: float, dt: float, meas: Any, ref: Any, state: Any) -> tuple[Any, Any]:
            # the estimates live in arrays between steps; a state built elsewhere (the
            # first step, a test) is converted once
            thk, thm = self._arrays if self._last is state else (
                np.array(state.theta_k, dtype=float), np.array(state.theta_m, dtype=float))
            self._last = None  # the arrays are about to change: valid for the new state only
            x, q, rx, rxd, rxdd = meas.x, meas.q, ref.x, ref.xd, ref.xdd
            a, b = self._coef
            g = self.gains
            out = self._out
            held = self._freeze and t < state.hold_until_s  # Law._hold's time part
            adapt = self.adaptive and not held
            io = self._io
            qc = state.qc
            io[:] = (x[0], x[1], q[0], q[1], rx[0], rx[1], rxd[0], rxd[1], rxdd[0], rxdd[1],
                     qc[0], qc[1], g.delta, g.rho, a, b, dt, adapt, *self._grav,
                     self.adapt.max_condition, self._freeze)
            ok = self._kernel(io, self._par, thk, thm, self._ym, out)
            if not ok:  # a singular pose: the generic step raises the error naming it
                return super().update(t, dt, meas, ref, state)
            o = out.tolist()
            cond, invert = condition_guard(o[7], self.adapt.max_condition)
            # floats, not numpy scalars, from here on: the supervisor, the drives and the
            # log take them several times faster
            if not invert:  # as Law._effort: the safe effort
                u, nsat, feasible = list(self._safe_u), 0, False
            else:
                u, nsat, feasible = o[0:2], int(o[4]), True
            until = adaptation_hold(t, nsat > 0 or not feasible, state.hold_until_s,
                                    self._freeze, self.adapt.hold_after_clip_s)[1]
            th_k = tuple(thk.tolist()) if self.adaptive else state.theta_k
            th_m = tuple(thm.tolist()) if self.adaptive else state.theta_m
            new = LawState((o[5], o[6]), th_k, th_m, state.saturations + (nsat > 0),
                           state.infeasible + (not feasible), until)
            self._last, self._arrays = new, (thk, thm)
            return Command(u, (o[2], o[3]), nsat, feasible, cond), new  # type: ignore[arg-type]

    _T1_CLASS = DiamondTheorem1
    return _T1_CLASS

