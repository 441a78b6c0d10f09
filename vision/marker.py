"""Bright-marker detection: threshold and intensity-weighted centroid.

Two entry points: :func:`find_full_frame` searches the whole image (acquisition) and
:func:`centroid_in_window` refines or tracks in a small window around a predicted
position. Both subtract the local background and weight every pixel of the blob
(dilated by one pixel so partly covered edge pixels count) by its intensity above
background, which makes the centroid linear in pixel coverage and so unbiased to
a few hundredths of a pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_KERNEL = np.ones((3, 3), np.uint8)


@dataclass(frozen=True, slots=True)
class MarkerParams:
    """Detection settings.

    Attributes:
        threshold_dn: grey levels above the background a pixel needs to be part of the
            marker (1–254).
        window_px: side of the tracking window, px (8–256).
        min_area_px, max_area_px: accepted blob area range, px.
    """

    threshold_dn: float = 40.0
    window_px: int = 32
    min_area_px: int = 3
    max_area_px: int = 5000

    def __post_init__(self) -> None:
        if not 1.0 <= self.threshold_dn <= 254.0:
            raise ValueError(f"threshold_dn={self.threshold_dn}: allowed [1, 254] grey levels")
        if not 8 <= self.window_px <= 256:
            raise ValueError(f"window_px={self.window_px}: allowed [8, 256] px")
        if not 1 <= self.min_area_px <= self.max_area_px:
            raise ValueError(
                f"min_area_px={self.min_area_px}, max_area_px={self.max_area_px}: "
                "allowed 1 ≤ min ≤ max"
            )


def centroid_in_window(
    image: np.ndarray, center_uv: np.ndarray, params: MarkerParams
) -> tuple[np.ndarray, float] | None:
    """Intensity-weighted centroid of the marker in a window around ``center_uv``.

    Returns:
        ((u, v) in full-image pixels, blob area px), or None when no blob of an
        accepted size lies in the window or it touches the window's edge (the marker
        has moved out of it).
    """
    h, w = image.shape[:2]
    half = params.window_px // 2
    u0 = int(round(float(center_uv[0]))) - half
    v0 = int(round(float(center_uv[1]))) - half
    a0, b0 = max(u0, 0), max(v0, 0)
    a1, b1 = min(u0 + params.window_px, w), min(v0 + params.window_px, h)
    if a1 - a0 < 4 or b1 - b0 < 4:
        return None
    win = image[b0:b1, a0:a1].astype(np.float32)
    bg = float(np.median(win))
    mask = win > bg + params.threshold_dn
    area = int(np.count_nonzero(mask))
    if area < params.min_area_px or area > params.max_area_px:
        return None
    if (
        (mask[0].any() and b0 > 0)
        or (mask[-1].any() and b1 < h)
        or (mask[:, 0].any() and a0 > 0)
        or (mask[:, -1].any() and a1 < w)
    ):
        return None
    mask = cv2.dilate(mask.view(np.uint8), _KERNEL).astype(bool)
    weight = np.where(mask, win - bg, 0.0)
    total = float(weight.sum())
    if total <= 0:
        return None
    ys, xs = np.mgrid[b0:b1, a0:a1]
    return np.array([(weight * xs).sum() / total, (weight * ys).sum() / total]), float(area)


def find_full_frame(image: np.ndarray, params: MarkerParams) -> tuple[np.ndarray, float] | None:
    """Search the whole image for the marker; the brightest blob of an accepted size.

    Returns:
        ((u, v) px, blob area px) refined by :func:`centroid_in_window`, or None.
    """
    # Background from a sparse sample: the marker covers a tiny part of the frame.
    bg = float(np.median(image[::16, ::16]))
    level = min(bg + params.threshold_dn, 254.0)
    _, binary = cv2.threshold(image, level, 255, cv2.THRESH_BINARY)
    n, _, stats, cents = cv2.connectedComponentsWithStats(binary, connectivity=8)
    best, best_score = None, -1.0
    for i in range(1, n):
        area = stats[i, cv2.CC_STAT_AREA]
        if not params.min_area_px <= area <= params.max_area_px:
            continue
        if area > best_score:
            best, best_score = cents[i], float(area)
    if best is None:
        return None
    side = int(np.clip(2 * np.sqrt(best_score) + 8, params.window_px, 256))
    refine = MarkerParams(params.threshold_dn, side, params.min_area_px, params.max_area_px)
    return centroid_in_window(image, best, refine)
