"""Stereo geometry: undistortion, triangulation, rigid registration.

Conventions (OpenCV's): the left camera frame is the stereo reference; the right
camera sees ``p_right = R p_left + T`` (T in m); the task frame is reached by
``p_task = R_task_cam p_left + t_task_cam``.
"""

from __future__ import annotations

import cv2
import numpy as np

_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 1e-12)


def undistort(K: np.ndarray, D: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Normalised, undistorted image coordinates of pixel points, shape (N, 2).

    Iterates to 1e-12 rather than OpenCV's default 5 iterations, which leave
    ~0.05 px of error at the corners of a lens with k1 ≈ −0.1.
    """
    pts = np.asarray(uv, dtype=np.float64).reshape(-1, 1, 2)
    out = cv2.undistortPoints(pts, K, D, None, None, criteria=_UNDISTORT_CRITERIA)
    return out.reshape(-1, 2)


def triangulate(
    n_left: np.ndarray, n_right: np.ndarray, R: np.ndarray, T: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Midpoint triangulation of normalised coordinates.

    Args:
        n_left, n_right: undistorted normalised coordinates, shape (N, 2).
        R, T: right camera pose w.r.t. the left.
    Returns:
        (points, gap): points in the left camera frame, shape (N, 3), m; and the
        shortest distance between the two rays, shape (N,), m (0 for a perfect pair).
    """
    nl = np.asarray(n_left, float).reshape(-1, 2)
    nr = np.asarray(n_right, float).reshape(-1, 2)
    d1 = np.column_stack([nl, np.ones(len(nl))])
    d2 = np.column_stack([nr, np.ones(len(nr))]) @ R  # R^T applied to row vectors
    c2 = -R.T @ np.asarray(T, float).reshape(3)
    # minimise |l1 d1 - (c2 + l2 d2)|^2 for each pair
    a = np.einsum("ij,ij->i", d1, d1)
    b = np.einsum("ij,ij->i", d1, d2)
    c = np.einsum("ij,ij->i", d2, d2)
    e = d1 @ c2
    f = d2 @ c2
    den = a * c - b * b
    den = np.where(np.abs(den) < 1e-15, 1e-15, den)
    l1 = (c * e - b * f) / den
    l2 = (b * e - a * f) / den
    p1 = l1[:, None] * d1
    p2 = c2 + l2[:, None] * d2
    return (p1 + p2) / 2, np.linalg.norm(p1 - p2, axis=1)


def rigid_fit(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Rotation and translation with ``dst ≈ R src + t`` (least squares, Kabsch).

    Args:
        src, dst: corresponding points, shape (N, 3), N ≥ 3 and not collinear.
    Returns:
        (R, t, rms) with rms the residual in the units of the points.
    Raises:
        ValueError: fewer than 3 points, or points (nearly) collinear.
    """
    s = np.asarray(src, float).reshape(-1, 3)
    d = np.asarray(dst, float).reshape(-1, 3)
    if len(s) != len(d) or len(s) < 3:
        raise ValueError(f"rigid_fit: {len(s)} and {len(d)} points; need ≥ 3 pairs")
    cs, cd = s.mean(axis=0), d.mean(axis=0)
    H = (s - cs).T @ (d - cd)
    U, S, Vt = np.linalg.svd(H)
    if S[1] < 1e-9 * max(S[0], 1e-300):
        raise ValueError("rigid_fit: points are collinear; need 3 non-collinear points")
    sign = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    R = Vt.T @ np.diag([1.0, 1.0, sign]) @ U.T
    t = cd - R @ cs
    rms = float(np.sqrt(np.mean(np.sum((s @ R.T + t - d) ** 2, axis=1))))
    return R, t, rms
