"""The stereo marker tracker: acquire on the full frame, then track in a small window
around the predicted position; undistort, triangulate, express in the task frame.

:class:`StereoTracker` is pure processing (no threads, no clock): the capture time
comes with every frame pair, so a replayed or simulated sequence gives the same
results bit for bit. The HAL backends in :mod:`hal.tracker_vision` run it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vision.calibration import StereoCalibration
from vision.errors import CalibrationError
from vision.marker import MarkerParams, centroid_in_window, find_full_frame


@dataclass(frozen=True, slots=True)
class TrackResult:
    """One processed stereo pair.

    Attributes:
        x: task-space position in the cable plane (x, y), m; NaN when not ok.
        z_m: out-of-plane coordinate of the triangulated point, m (the marker is in the
            plane z = 0, so this is a residual that exposes calibration or matching errors).
        t_capture: capture time of the pair, s.
        ok: the marker was found in both images and the rays agree.
        mode: ``"acquire"`` (full-frame search this pair) or ``"track"`` (window).
        dropout: the marker was lost on this pair (missing frame, not found, or rays
            too far apart).
        uv_left, uv_right: marker centroids, px (NaN when not found).
        ray_gap_m: distance between the two rays at closest approach, m.
        seq: index of the pair in the tracker's sequence (0-based).
        reacquired: True on the first good pair after a dropout.
    """

    x: np.ndarray
    z_m: float
    t_capture: float
    ok: bool
    mode: str
    dropout: bool
    uv_left: np.ndarray
    uv_right: np.ndarray
    ray_gap_m: float
    seq: int
    reacquired: bool = False


_NAN2 = np.array([np.nan, np.nan])


class StereoTracker:
    """Marker tracker over a registered stereo calibration.

    Args:
        calibration: a calibration with the task-frame registration.
        params: marker detection settings.
        max_ray_gap_m: pairs whose rays miss each other by more are rejected, m (> 0).
        max_plane_offset_m: pairs triangulated farther than this from the cable plane
            are rejected, m (> 0).
    Raises:
        CalibrationError: the calibration has no task-frame registration.
    """

    def __init__(
        self,
        calibration: StereoCalibration,
        params: MarkerParams | None = None,
        max_ray_gap_m: float = 0.01,
        max_plane_offset_m: float = 0.1,
    ) -> None:
        if not calibration.registered:
            raise CalibrationError(
                "StereoTracker needs a calibration with a task-frame registration "
                "(paradapt calibrate --register-board / --register-points)"
            )
        if not max_ray_gap_m > 0:
            raise ValueError(f"max_ray_gap_m={max_ray_gap_m}: allowed > 0 m")
        if not max_plane_offset_m > 0:
            raise ValueError(f"max_plane_offset_m={max_plane_offset_m}: allowed > 0 m")
        self.calibration = calibration
        self.params = params or MarkerParams()
        self.max_ray_gap_m = max_ray_gap_m
        self.max_plane_offset_m = max_plane_offset_m
        self.reset()

    def reset(self) -> None:
        """Forget the track: the next pair is searched on the full frame."""
        self._seq = 0
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None
        self._vel = (np.zeros(2), np.zeros(2))
        self._lost = True
        self.dropouts = 0
        self.reacquisitions = 0

    @property
    def tracking(self) -> bool:
        """True when the next pair will be searched in a window."""
        return self._last is not None

    def _predict(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        assert self._last is not None
        t0, ul, ur = self._last
        dt = t - t0
        return ul + self._vel[0] * dt, ur + self._vel[1] * dt

    def process(
        self, left: np.ndarray | None, right: np.ndarray | None, t_capture: float
    ) -> TrackResult:
        """Process one stereo pair captured at ``t_capture`` (s); None images are a lost frame."""
        seq = self._seq
        self._seq += 1
        mode = "track" if self._last is not None else "acquire"
        if left is None or right is None:
            return self._fail(t_capture, mode, seq)
        found = None
        if self._last is not None:
            pl, pr = self._predict(t_capture)
            a = centroid_in_window(left, pl, self.params)
            b = centroid_in_window(right, pr, self.params) if a is not None else None
            if a is not None and b is not None:
                found = (a[0], b[0])
        if found is None:
            # lost in the window (or never acquired): search the full frames
            mode = "acquire"
            a = find_full_frame(left, self.params)
            b = find_full_frame(right, self.params) if a is not None else None
            if a is not None and b is not None:
                found = (a[0], b[0])
        if found is None:
            return self._fail(t_capture, mode, seq)
        uvl, uvr = found
        p_cam, gap = self.calibration.triangulate_px(uvl, uvr)
        p = self.calibration.to_task(p_cam)[0]
        if gap[0] > self.max_ray_gap_m or abs(p[2]) > self.max_plane_offset_m:
            return self._fail(t_capture, mode, seq, uvl, uvr, float(gap[0]))
        # velocity only from two consecutive tracked pairs: after a full-frame search the
        # displacement may be a jump, not motion
        if mode == "track" and self._last is not None and t_capture > self._last[0]:
            dt = t_capture - self._last[0]
            self._vel = ((uvl - self._last[1]) / dt, (uvr - self._last[2]) / dt)
        else:
            self._vel = (np.zeros(2), np.zeros(2))
        self._last = (t_capture, uvl, uvr)
        reacq = self._lost and seq > 0
        if reacq:
            self.reacquisitions += 1
        self._lost = False
        return TrackResult(
            x=p[:2].copy(),
            z_m=float(p[2]),
            t_capture=t_capture,
            ok=True,
            mode=mode,
            dropout=False,
            uv_left=uvl,
            uv_right=uvr,
            ray_gap_m=float(gap[0]),
            seq=seq,
            reacquired=reacq,
        )

    def _fail(
        self,
        t_capture: float,
        mode: str,
        seq: int,
        uvl: np.ndarray = _NAN2,
        uvr: np.ndarray = _NAN2,
        gap: float = float("nan"),
    ) -> TrackResult:
        self.dropouts += 1
        self._lost = True
        self._last = None
        self._vel = (np.zeros(2), np.zeros(2))
        return TrackResult(
            x=_NAN2.copy(),
            z_m=float("nan"),
            t_capture=t_capture,
            ok=False,
            mode=mode,
            dropout=True,
            uv_left=uvl,
            uv_right=uvr,
            ray_gap_m=gap,
            seq=seq,
        )
