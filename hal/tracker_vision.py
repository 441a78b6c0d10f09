"""HAL tracker backends over :mod:`vision`: lockstep for simulation, threaded for cameras.

:class:`LockstepVisionTracker` renders and processes a stereo pair from the simulated
rig whenever the loop's time passes a frame time ``k / rate_hz``; it is deterministic
and costs ~1 ms of CPU per pair. :class:`ThreadedVisionTracker` processes a
:class:`vision.sources.FrameSource` in its own thread; ``read`` only takes the latest
result under a lock and never waits for the cameras.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from hal.base import Status, Tracker, TrackerSample
from hal.errors import ConfigureError
from vision.calibration import StereoCalibration
from vision.errors import VisionError
from vision.marker import MarkerParams
from vision.sources import FrameSource
from vision.tracker import StereoTracker, TrackResult

#: slack when comparing loop times with frame times, s (absorbs float rounding of k·dt)
_EPS_S = 1e-9


class _Releaser:
    """Holds processed samples until their release time; hands out the newest due one."""

    def __init__(self) -> None:
        self.pending: deque[tuple[float, TrackerSample]] = deque()
        self.last: TrackerSample | None = None

    def push(self, t_release: float, sample: TrackerSample) -> None:
        self.pending.append((t_release, sample))

    def pop(self, t: float) -> tuple[Status, TrackerSample | None]:
        fresh = None
        while self.pending and self.pending[0][0] <= t + _EPS_S:
            fresh = self.pending.popleft()[1]
        if fresh is None:
            return Status.STALE, self.last
        self.last = fresh
        return Status.OK, fresh


class LockstepVisionTracker(Tracker):
    """Simulated camera + real tracker code, stepped by the loop's time.

    Args:
        truth_fn: returns the plant's true task position (2- or 3-vector, m) when called.
        rig: the simulated stereo rig that renders the images.
        calibration: the calibration the tracker uses (made from rendered views, or
            the rig's truth).
        rate_hz: camera frame rate, Hz (1–1000).
        latency_s: delay from capture to availability, s (0–1).
        params: marker detection settings.
        t0_s: capture time of frame 0, s.

    ``read(t)`` captures frame k when ``t ≥ t0 + k / rate_hz`` (the truth at the first
    read past that time; frames the loop stepped over are counted in ``skipped``),
    and returns the newest sample with ``t_capture + latency_s ≤ t``.
    """

    def __init__(
        self,
        truth_fn: Callable[[], np.ndarray],
        rig: Any,
        calibration: StereoCalibration,
        rate_hz: float = 100.0,
        latency_s: float = 0.0,
        params: MarkerParams | None = None,
        t0_s: float = 0.0,
    ) -> None:
        super().__init__()
        if not 1.0 <= rate_hz <= 1000.0:
            raise ValueError(f"rate_hz={rate_hz}: allowed [1, 1000] Hz")
        if not 0.0 <= latency_s <= 1.0:
            raise ValueError(f"latency_s={latency_s}: allowed [0, 1] s")
        self.truth_fn = truth_fn
        self.rig = rig
        self.calibration = calibration
        self.rate_hz = rate_hz
        self.latency_s = latency_s
        self.t0_s = t0_s
        self.tracker = StereoTracker(calibration, params)
        self._k = 0
        self._out = _Releaser()
        self.skipped = 0
        self.last_result: TrackResult | None = None

    def _on_configure(self) -> None:
        self.tracker.reset()
        self._k = 0
        self._out = _Releaser()
        self.skipped = 0

    def _read(self, t: float) -> tuple[Status, TrackerSample | None]:
        # index of the newest frame due at t
        due = int(np.floor((t - self.t0_s) * self.rate_hz + 1e-6))
        if due >= self._k:
            self.skipped += due - self._k
            k = due
            t_cap = self.t0_s + k / self.rate_hz
            imgs = self.rig.render(self.truth_fn(), frame=k)
            res = (
                self.tracker.process(None, None, t_cap)
                if imgs is None
                else self.tracker.process(imgs[0], imgs[1], t_cap)
            )
            self.last_result = res
            self._k = k + 1
            if res.ok:
                self._out.push(t_cap + self.latency_s, TrackerSample(res.x, t_cap, k))
                self.fault = ""
            else:
                self.fault = f"marker lost at t={t_cap:.3f} s (frame {k})"
        return self._out.pop(t)

    @property
    def dropouts(self) -> int:
        """Pairs on which the marker was lost (including dropped frames)."""
        return self.tracker.dropouts


class ThreadedVisionTracker(Tracker):
    """Real cameras (or a replay) processed in a background thread.

    Args:
        source: the frame source; opened in ``configure``, closed in ``shutdown``.
        calibration: registered stereo calibration.
        params: marker detection settings.
        history: how many recent samples are kept for ``read(t)`` to choose from.

    ``read(t)`` returns the newest sample captured at or before ``t`` that it has not
    returned yet (``Status.OK``), else ``(Status.STALE, last)``; ``Status.ERROR`` once
    the thread has died of an exception (text in ``fault``).
    """

    def __init__(
        self,
        source: FrameSource,
        calibration: StereoCalibration,
        params: MarkerParams | None = None,
        history: int = 16,
    ) -> None:
        super().__init__()
        self.source = source
        self.tracker = StereoTracker(calibration, params)
        self._lock = threading.Lock()
        self._cond = threading.Condition(self._lock)
        self._samples: deque[TrackerSample] = deque(maxlen=history)
        self._processed = 0
        self._ended = False
        self._error = ""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_seq = -1
        self._last: TrackerSample | None = None

    def _on_configure(self) -> None:
        try:
            self.source.open()
        except (VisionError, OSError) as exc:
            raise ConfigureError(f"tracker source: {exc}") from exc
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="vision-tracker", daemon=True)
        self._thread.start()

    def _on_shutdown(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self.source.close()

    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                pair = self.source.read()
                if pair is None:
                    break
                res = self.tracker.process(pair.left, pair.right, pair.t_capture)
                with self._cond:
                    if res.ok:
                        self._samples.append(TrackerSample(res.x, res.t_capture, res.seq))
                    self._processed += 1
                    self._cond.notify_all()
        except Exception as exc:  # the loop must see the failure as a status, not a crash
            with self._cond:
                self._error = f"{type(exc).__name__}: {exc}"
        finally:
            with self._cond:
                self._ended = True
                self._cond.notify_all()

    def wait_processed(self, count: int, timeout_s: float = 10.0) -> bool:
        """Block until ``count`` pairs have been processed or the source ended (for
        tools and tests; the control loop never calls it). True if reached."""
        with self._cond:
            self._cond.wait_for(lambda: self._processed >= count or self._ended, timeout_s)
            return self._processed >= count

    @property
    def processed(self) -> int:
        """Pairs processed so far."""
        with self._lock:
            return self._processed

    def _read(self, t: float) -> tuple[Status, TrackerSample | None]:
        with self._lock:
            if self._error:
                self.fault = self._error
                return Status.ERROR, self._last
            best = None
            for s in reversed(self._samples):
                if s.t_capture <= t + _EPS_S:
                    best = s
                    break
        if best is None or best.seq <= self._last_seq:
            return Status.STALE, self._last
        self._last_seq = best.seq
        self._last = best
        return Status.OK, best


def rendered_calibration(rig: Any, views: int = 10, seed: int = 1) -> StereoCalibration:
    """Calibrate ``rig`` the way the lab does: ChArUco views, then a board laid in the
    cable plane for the task-frame registration (~3 s for 10 views).

    Args:
        rig: a :class:`sim_backend.camera.SimStereoRig`.
        views: calibration views to render (≥ 6).
        seed: pose/noise seed of the views.
    """
    from vision.boards import BoardSpec
    from vision.calibration import calibrate_stereo, plane_board_pose, register_from_board

    spec = BoardSpec()
    report = calibrate_stereo(rig.render_board_views(spec, views, seed), spec, half_split=False)
    R, t = plane_board_pose((0.7, 1.3))
    left, right = rig.render_board(spec, R, t)
    return register_from_board(report.calibration, left, right, spec, R, t)


def lockstep_vision_factory(
    scn: Any, rig: Any, calibration: StereoCalibration | str = "rendered"
) -> Callable[[Callable[[], np.ndarray]], LockstepVisionTracker]:
    """A ``tracker_factory`` for :func:`sim_backend.rig.open_sim_rig` from a scenario.

    Reads ``scn.sensors`` keys ``camera_rate_hz``, ``camera_latency_s`` and
    ``camera_dropout`` and ``scn.seed``; ``camera_noise_m`` does not apply (the noise
    is the rendered images' pixel noise).

    Args:
        scn: a :class:`paradapt.scenario.Scenario`.
        calibration: a calibration, ``"rendered"`` (calibrate from rendered views, as
            in the lab) or ``"truth"`` (the rig's true parameters).
        rig: the simulated stereo rig (a :class:`sim_backend.camera.SimStereoRig`; the
            caller builds it, so that the HAL does not import the simulator).
    """
    s = scn.sensors
    calib: StereoCalibration
    if not isinstance(calibration, str):
        calib = calibration
    elif calibration == "rendered":
        calib = rendered_calibration(rig)
    elif calibration == "truth":
        calib = rig.truth.calibration()
    else:
        raise ValueError(
            f"calibration={calibration!r}: allowed 'rendered', 'truth' or a StereoCalibration"
        )
    rate = float(s.get("camera_rate_hz", 100.0))
    latency = float(s.get("camera_latency_s", 0.0))

    def factory(truth_fn: Callable[[], np.ndarray]) -> LockstepVisionTracker:
        return LockstepVisionTracker(truth_fn, rig, calib, rate_hz=rate, latency_s=latency)

    return factory


#: keys of a camera tracker's configuration, with their defaults (None = required)
CAMERA_CONFIG_KEYS: dict[str, Any] = {
    "calibration": None,  # path of the calibration file (paradapt calibrate --out)
    "left": 0,  # device index or URL of the left camera
    "right": 1,
    "width": 1280,  # px
    "height": 720,  # px
    "fps": 100.0,  # Hz
    "exposure": None,  # CAP_PROP_EXPOSURE value, driver units; None leaves it
    "verify_frames": 0,  # pairs grabbed at configure to measure the rate (0 = trust the driver)
    "fps_tolerance": 0.05,  # relative shortfall accepted
    "window_px": 32,  # tracking window side, px
    "threshold_dn": 40.0,  # marker threshold above background, grey levels
}


def camera_tracker_from_config(
    config: dict[str, Any], capture_factory: Callable[..., Any] | None = None
) -> ThreadedVisionTracker:
    """A :class:`ThreadedVisionTracker` over two live cameras from a configuration mapping
    (for example the ``tracker:`` section of a deploy/ hardware YAML); keys and defaults
    in :data:`CAMERA_CONFIG_KEYS`.

    The calibration is loaded with the configured resolution, so a calibration made at
    another image size is refused here, before any camera is opened.

    Raises:
        ValueError: an unknown or missing key, or a bad value (the message names it).
        vision.errors.CalibrationFileError: the calibration file is missing, of the wrong
            schema, or for another image size.
    """
    import cv2

    from vision.interop import load_calibration as load  # any supported format
    from vision.sources import CameraPairSource

    unknown = sorted(set(config) - set(CAMERA_CONFIG_KEYS))
    if unknown:
        raise ValueError(f"tracker config: unknown key(s) {unknown}; allowed: {sorted(CAMERA_CONFIG_KEYS)}")
    cfg = {**CAMERA_CONFIG_KEYS, **config}
    if cfg["calibration"] is None:
        raise ValueError("tracker config: 'calibration' (path of the calibration file) missing")
    width, height = int(cfg["width"]), int(cfg["height"])
    calib = load(cfg["calibration"], image_size=(width, height))
    source = CameraPairSource(
        cfg["left"],
        cfg["right"],
        width=width,
        height=height,
        fps=float(cfg["fps"]),
        exposure=None if cfg["exposure"] is None else float(cfg["exposure"]),
        fps_tolerance=float(cfg["fps_tolerance"]),
        verify_frames=int(cfg["verify_frames"]),
        capture_factory=capture_factory or cv2.VideoCapture,
    )
    params = MarkerParams(threshold_dn=float(cfg["threshold_dn"]), window_px=int(cfg["window_px"]))
    return ThreadedVisionTracker(source, calib, params)
