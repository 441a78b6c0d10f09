"""Rotation helpers of rigid platforms: SO(3)'s exponential and left Jacobian (with its
time derivative) for spatial platforms, and the planar rotation and cross products.

Pure functions of numpy arrays, shared by the described robots' model
(:mod:`control.robots.described`) and their 1 kHz law step (:mod:`control.described_step`).
"""

from __future__ import annotations

import math

import numpy as np


def hat(v: np.ndarray) -> np.ndarray:
    """[v]×, the cross-product matrix."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def expm_so3(phi: np.ndarray) -> np.ndarray:
    """exp([φ]×) by Rodrigues' formula (series near 0)."""
    th2 = float(phi @ phi)
    k = hat(phi)
    if th2 < 1e-12:
        return np.eye(3) + k + 0.5 * k @ k
    th = math.sqrt(th2)
    return np.eye(3) + (math.sin(th) / th) * k + ((1.0 - math.cos(th)) / th2) * k @ k


def _jl_coeffs(th2: float) -> tuple[float, float, float, float]:
    """α, β of T = I + α Φ + β Φ² and α'/θ, β'/θ (series for small θ)."""
    if th2 < 1e-6:
        return (0.5 - th2 / 24.0 + th2 * th2 / 720.0, 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0,
                -1.0 / 12.0 + th2 / 180.0, -1.0 / 60.0 + th2 / 1260.0)
    th = math.sqrt(th2)
    s, c = math.sin(th), math.cos(th)
    a = (1.0 - c) / th2
    b = (th - s) / (th2 * th)
    da = (th * s - 2.0 * (1.0 - c)) / (th2 * th2)
    db = ((1.0 - c) * th - 3.0 * (th - s)) / (th2 * th2 * th)
    return a, b, da, db


def left_jacobian(phi: np.ndarray) -> np.ndarray:
    """T(φ) with ω = T(φ) φ̇ for R = exp([φ]×) R₀ (ω in the world frame)."""
    a, b, _, _ = _jl_coeffs(float(phi @ phi))
    k = hat(phi)
    return np.eye(3) + a * k + b * k @ k


def left_jacobian_and_dot(phi: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T(φ), dT/dt along φ̇ = v), sharing the work of :func:`left_jacobian` and
    :func:`left_jacobian_dot`."""
    a, b, da, db = _jl_coeffs(float(phi @ phi))
    k = hat(phi)
    kk = k @ k
    kv = hat(v)
    pv = float(phi @ v)
    return (np.eye(3) + a * k + b * kk,
            da * pv * k + a * kv + db * pv * kk + b * (k @ kv + kv @ k))


def left_jacobian_dot(phi: np.ndarray, v: np.ndarray) -> np.ndarray:
    """dT/dt = Σ_j ∂T/∂φ_j v_j, the derivative of T(φ) along φ̇ = v."""
    a, b, da, db = _jl_coeffs(float(phi @ phi))
    k = hat(phi)
    kv = hat(v)
    pv = float(phi @ v)
    return da * pv * k + a * kv + db * pv * (k @ k) + b * (k @ kv + kv @ k)


def _lmat(v: np.ndarray) -> np.ndarray:
    """L(v) with I v = L(v) (Ixx, Iyy, Izz, Ixy, Ixz, Iyz)."""
    return np.array([[v[0], 0.0, 0.0, v[1], v[2], 0.0],
                     [0.0, v[1], 0.0, v[0], 0.0, v[2]],
                     [0.0, 0.0, v[2], 0.0, v[0], v[1]]])


_I1 = np.array([1, 2, 0])
_I2 = np.array([2, 0, 1])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b row-wise for arrays (k, 3) (np.cross is several times slower on small arrays)."""
    return a[:, _I1] * b[:, _I2] - a[:, _I2] * b[:, _I1]


def _rot2(th: float) -> np.ndarray:
    c, s = math.cos(th), math.sin(th)
    return np.array([[c, -s], [s, c]])


def _cross2(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """z-component of r × v for rows of 2-vectors."""
    return r[..., 0] * v[..., 1] - r[..., 1] * v[..., 0]


def rotation_and_jacobians(phi: np.ndarray, v: np.ndarray,
                           r0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(exp([φ]×) R₀, T(φ), Ṫ along v) in scalar arithmetic for the 1 kHz step (the same
    formulas as :func:`expm_so3` and :func:`left_jacobian_and_dot`, several small numpy
    calls fewer)."""
    p0, p1, p2 = phi.tolist()
    v0, v1, v2 = v.tolist()
    th2 = p0 * p0 + p1 * p1 + p2 * p2
    a, b, da, db = _jl_coeffs(th2)
    if th2 < 1e-12:
        s_, c_ = 1.0, 0.5
    else:
        th = math.sqrt(th2)
        s_, c_ = math.sin(th) / th, (1.0 - math.cos(th)) / th2
    k = ((0.0, -p2, p1), (p2, 0.0, -p0), (-p1, p0, 0.0))
    kk = ((-(p1 * p1 + p2 * p2), p0 * p1, p0 * p2), (p0 * p1, -(p0 * p0 + p2 * p2), p1 * p2),
          (p0 * p2, p1 * p2, -(p0 * p0 + p1 * p1)))
    kv = ((0.0, -v2, v1), (v2, 0.0, -v0), (-v1, v0, 0.0))
    pv = p0 * v0 + p1 * v1 + p2 * v2
    r3 = range(3)
    # K V + V K for skew K, V: φ vᵀ + v φᵀ − 2 (φ·v) I
    kvvk = [[p * q + p_ * q_ for q, q_ in zip((v0, v1, v2), (p0, p1, p2), strict=True)]
            for p, p_ in zip((p0, p1, p2), (v0, v1, v2), strict=True)]
    for i in r3:
        kvvk[i][i] -= 2.0 * pv
    eye = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    ex = [[eye[i][j] + s_ * k[i][j] + c_ * kk[i][j] for j in r3] for i in r3]
    t = [[eye[i][j] + a * k[i][j] + b * kk[i][j] for j in r3] for i in r3]
    td = [[da * pv * k[i][j] + a * kv[i][j] + db * pv * kk[i][j] + b * kvvk[i][j] for j in r3]
          for i in r3]
    return np.array(ex) @ r0, np.array(t), np.array(td)
