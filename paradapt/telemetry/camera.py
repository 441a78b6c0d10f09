"""The stereo images of a vision tracker, tapped into the telemetry's camera channels."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from paradapt.telemetry.sender import Telemetry


class CameraTap:
    """Wraps a tracker's :class:`vision.tracker.StereoTracker` (``process(left, right,
    t_capture)``) so that every ``decimation``-th pair, with the detections it gave, goes
    to the telemetry. Composed by :func:`attach_camera`; the tracker sees no change."""

    def __init__(self, inner: Any, telemetry: Telemetry, decimation: int) -> None:
        self.inner = inner
        self.telemetry = telemetry
        self.decimation = decimation
        self._n = 0

    def process(self, left: Any, right: Any, t_capture: float) -> Any:
        res = self.inner.process(left, right, t_capture)
        n = self._n
        self._n += 1
        if left is not None and right is not None and n % self.decimation == 0:
            pts = []
            for side, uv in (("left", getattr(res, "uv_left", None)),
                             ("right", getattr(res, "uv_right", None))):
                if uv is not None and all(math.isfinite(float(v)) for v in uv):
                    pts.append((side, float(uv[0]), float(uv[1])))
            self.telemetry.image(float(t_capture), left, right, pts)
        return res

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def _camera_holder(tracker: Any) -> Any:
    t = tracker
    while t is not None and not hasattr(getattr(t, "tracker", None), "process"):
        t = getattr(t, "inner", None)
    return t


def has_camera(tracker: Any) -> bool:
    """Whether ``tracker`` (or the tracker a fault-injection wrapper holds) sees images."""
    return _camera_holder(tracker) is not None


def attach_camera(telemetry: Telemetry, tracker: Any, decimation: int) -> bool:
    """Tap the stereo images of ``tracker`` (unwrapping fault-injection wrappers); True
    when it has cameras (a vision tracker), False otherwise (nothing changed)."""
    t = _camera_holder(tracker)
    if t is None:
        return False
    t.tracker = CameraTap(t.tracker, telemetry, decimation)
    return True
