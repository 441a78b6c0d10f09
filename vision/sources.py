"""Frame sources for the tracker: two live cameras, or recorded image pairs.

A source delivers :class:`FramePair` objects (left and right grayscale images and the
capture time). Capture times of :class:`CameraPairSource` come from the ``clock`` it
is given, which must be the control loop's clock (default ``time.monotonic``).
"""

from __future__ import annotations

import glob as _glob
import os
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from vision.errors import ImageInputError, SourceError


@dataclass(frozen=True, slots=True)
class FramePair:
    """A stereo pair: uint8 grayscale images and their capture time (s)."""

    left: np.ndarray
    right: np.ndarray
    t_capture: float


class FrameSource(ABC):
    """Something that yields stereo pairs; ``read`` returns None when it has ended."""

    def open(self) -> None:  # noqa: B027 - optional hook
        """Acquire the devices or files (idempotent)."""

    @abstractmethod
    def read(self) -> FramePair | None:
        """The next pair (may block until the cameras deliver it), or None at the end."""

    def close(self) -> None:  # noqa: B027
        """Release the devices (idempotent)."""

    def __enter__(self) -> FrameSource:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_gray(path: str | os.PathLike[str]) -> np.ndarray:
    """Read one image as uint8 grayscale.

    Raises:
        ImageInputError: the file is missing or not an image OpenCV can decode.
    """
    p = Path(path)
    if not p.is_file():
        raise ImageInputError(f"image {p} does not exist")
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ImageInputError(f"image {p} is unreadable (not an image OpenCV can decode)")
    return img


def pair_globs(left_glob: str, right_glob: str) -> list[tuple[str, str]]:
    """Pair the files matched by two globs in sorted order.

    Raises:
        ImageInputError: a glob matches nothing, or the counts differ.
    """
    left = sorted(_glob.glob(left_glob))
    right = sorted(_glob.glob(right_glob))
    if not left:
        raise ImageInputError(f"--left {left_glob!r} matches no file")
    if not right:
        raise ImageInputError(f"--right {right_glob!r} matches no file")
    if len(left) != len(right):
        raise ImageInputError(
            f"cannot pair images: --left matches {len(left)} files, --right {len(right)}; "
            "the two globs must match the same number of files (paired in sorted order)"
        )
    return list(zip(left, right, strict=True))


class ReplaySource(FrameSource):
    """Recorded image pairs, replayed in order.

    Args:
        pairs: (left path, right path) per frame.
        rate_hz: frame rate the pairs were recorded at, Hz (> 0); capture time of
            pair k is ``t0_s + k / rate_hz`` unless ``timestamps_s`` is given.
        t0_s: capture time of the first pair, s.
        timestamps_s: capture time of every pair, s (same length as ``pairs``).
        pace: when True, ``read`` sleeps until the loop clock reaches each capture
            time (replay at recorded speed); otherwise frames come as fast as read.
        clock, sleep: the loop clock and the sleep used for pacing.
    Raises:
        ImageInputError: no pairs, a missing file, or timestamps of the wrong length.
    """

    def __init__(
        self,
        pairs: Sequence[tuple[str | os.PathLike[str], str | os.PathLike[str]]],
        rate_hz: float = 100.0,
        t0_s: float = 0.0,
        timestamps_s: Sequence[float] | None = None,
        pace: bool = False,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not pairs:
            raise ImageInputError("replay source: no image pairs")
        if not rate_hz > 0:
            raise ValueError(f"rate_hz={rate_hz}: allowed > 0 Hz")
        for lp, rp in pairs:
            for p in (lp, rp):
                if not Path(p).is_file():
                    raise ImageInputError(f"replay source: image {p} does not exist")
        if timestamps_s is not None and len(timestamps_s) != len(pairs):
            raise ImageInputError(
                f"replay source: {len(timestamps_s)} timestamps for {len(pairs)} pairs"
            )
        self.pairs = list(pairs)
        self.rate_hz = rate_hz
        self.t0_s = t0_s
        self.timestamps_s = list(timestamps_s) if timestamps_s is not None else None
        self.pace = pace
        self._clock, self._sleep = clock, sleep
        self._k = 0

    @classmethod
    def from_globs(cls, left_glob: str, right_glob: str, **kw: Any) -> ReplaySource:
        """A replay of the files two globs match, paired in sorted order."""
        return cls(pair_globs(left_glob, right_glob), **kw)

    def read(self) -> FramePair | None:
        if self._k >= len(self.pairs):
            return None
        k = self._k
        self._k += 1
        lp, rp = self.pairs[k]
        left, right = read_gray(lp), read_gray(rp)
        if left.shape != right.shape:
            raise ImageInputError(
                f"pair {k}: {lp} is {left.shape[1]}x{left.shape[0]} but {rp} is "
                f"{right.shape[1]}x{right.shape[0]}"
            )
        t = self.timestamps_s[k] if self.timestamps_s is not None else self.t0_s + k / self.rate_hz
        if self.pace:
            wait = t - self._clock()
            if wait > 0:
                self._sleep(wait)
        return FramePair(left, right, float(t))


class CameraPairSource(FrameSource):
    """Two cameras through ``cv2.VideoCapture``.

    Args:
        left, right: device indices (or URLs/paths) of the two cameras.
        width, height: asked resolution, px.
        fps: asked frame rate, Hz.
        exposure: exposure setting passed to ``CAP_PROP_EXPOSURE`` (driver units;
            for V4L2 usually 100 µs steps) or None to leave the camera's setting.
        fps_tolerance: relative shortfall of the reported or measured rate accepted.
        verify_frames: when > 0, grab this many pairs at open and refuse the cameras
            if the measured rate is below ``fps × (1 − fps_tolerance)``.
        api: OpenCV capture backend (``cv2.CAP_ANY``, ``cv2.CAP_V4L2``, ...).
        clock: the loop clock; capture time = clock() right after both grabs.
        capture_factory: constructor of the capture objects (tests pass a fake).
    """

    def __init__(
        self,
        left: int | str = 0,
        right: int | str = 1,
        width: int = 1280,
        height: int = 720,
        fps: float = 100.0,
        exposure: float | None = None,
        fps_tolerance: float = 0.05,
        verify_frames: int = 0,
        api: int = cv2.CAP_ANY,
        clock: Callable[[], float] = time.monotonic,
        capture_factory: Callable[..., Any] = cv2.VideoCapture,
    ) -> None:
        if not (16 <= width <= 8192 and 16 <= height <= 8192):
            raise ValueError(f"width={width}, height={height}: allowed 16..8192 px")
        if not 0 < fps <= 1000:
            raise ValueError(f"fps={fps}: allowed (0, 1000] Hz")
        if not 0 <= fps_tolerance < 1:
            raise ValueError(f"fps_tolerance={fps_tolerance}: allowed [0, 1)")
        self.devices = (left, right)
        self.width, self.height, self.fps = width, height, fps
        self.exposure = exposure
        self.fps_tolerance = fps_tolerance
        self.verify_frames = verify_frames
        self.api = api
        self._clock = clock
        self._factory = capture_factory
        self._caps: list[Any] = []

    def open(self) -> None:
        if self._caps:
            return
        caps = []
        try:
            for dev in self.devices:
                cap = self._factory(dev, self.api)
                if not cap.isOpened():
                    raise SourceError(f"camera {dev!r} did not open")
                caps.append(cap)
                cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
                cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
                cap.set(cv2.CAP_PROP_FPS, self.fps)
                if self.exposure is not None:
                    cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)  # V4L2: 1 = manual
                    cap.set(cv2.CAP_PROP_EXPOSURE, self.exposure)
                w = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
                h = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
                f = float(cap.get(cv2.CAP_PROP_FPS))
                if (w, h) != (self.width, self.height):
                    raise SourceError(
                        f"camera {dev!r} delivers {w}x{h}; asked {self.width}x{self.height}"
                    )
                if f < self.fps * (1 - self.fps_tolerance):
                    raise SourceError(
                        f"camera {dev!r} reports {f:g} frames/s; asked {self.fps:g} "
                        f"(tolerance {self.fps_tolerance:.0%})"
                    )
            self._caps = caps
            if self.verify_frames > 0:
                self._verify_rate()
        except BaseException:
            for cap in caps:
                cap.release()
            self._caps = []
            raise

    def _verify_rate(self) -> None:
        stamps = []
        for _ in range(max(self.verify_frames, 2)):
            pair = self.read()
            if pair is None:
                raise SourceError("cameras stopped delivering frames during the rate check")
            stamps.append(pair.t_capture)
        rate = (len(stamps) - 1) / max(stamps[-1] - stamps[0], 1e-9)
        if rate < self.fps * (1 - self.fps_tolerance):
            raise SourceError(
                f"cameras deliver {rate:.1f} frames/s measured over {len(stamps)} "
                f"pairs; asked {self.fps:g} (tolerance {self.fps_tolerance:.0%})"
            )

    def read(self) -> FramePair | None:
        if not self._caps:
            raise SourceError("read() before open()")
        # grab both first, then decode, to keep the two exposures close in time
        if not all(cap.grab() for cap in self._caps):
            return None
        t = self._clock()
        imgs = []
        for cap in self._caps:
            ok, img = cap.retrieve()
            if not ok or img is None:
                return None
            if img.ndim == 3:
                img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            imgs.append(img)
        return FramePair(imgs[0], imgs[1], t)

    def close(self) -> None:
        for cap in self._caps:
            cap.release()
        self._caps = []
