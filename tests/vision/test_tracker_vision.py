"""HAL tracker backends over vision: lockstep (simulation) and threaded (cameras, replay)."""

from __future__ import annotations

import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from hal.base import Status
from hal.errors import ConfigureError
from hal.tracker_vision import LockstepVisionTracker, ThreadedVisionTracker
from sim_backend.camera import SimStereoRig
from tests.vision.conftest import truth_calibration
from vision.errors import ImageInputError, SourceError
from vision.sources import CameraPairSource, FramePair, FrameSource, ReplaySource


class _Plant:
    """A stand-in plant: a circle of radius 0.2 m at 0.5 Hz around (1.08, 0.9)."""

    def __init__(self) -> None:
        self.t = 0.0

    def at(self, t: float) -> np.ndarray:
        w = 2 * np.pi * 0.5
        return np.array([1.08 + 0.2 * np.cos(w * t), 0.9 + 0.2 * np.sin(w * t)])

    def __call__(self) -> np.ndarray:
        return self.at(self.t)


def _run(tracker: LockstepVisionTracker, plant: _Plant, n_ticks: int, dt: float = 1e-3):
    out = []
    for i in range(n_ticks):
        t = i * dt
        plant.t = t
        out.append((t, *tracker.read(t)))
    return out


def test_lockstep_frames_at_rate_and_stale_between(rig) -> None:
    plant = _Plant()
    trk = LockstepVisionTracker(plant, rig, truth_calibration(rig), rate_hz=100.0)
    assert trk.read(0.0) == (Status.ERROR, None)  # before configure
    with trk:
        log = _run(trk, plant, 200)
    ok = [(t, s) for t, st, s in log if st is Status.OK]
    assert [round(t, 6) for t, _ in ok] == [round(0.01 * k, 6) for k in range(20)]
    assert [s.seq for _, s in ok] == list(range(20))
    for _, s in ok:
        assert np.linalg.norm(s.x - plant.at(s.t_capture)) < 3e-4
    stale = [(st, s) for t, st, s in log if st is Status.STALE]
    assert len(stale) == 180 and all(s is not None for _, s in stale)
    assert trk.last_result is not None and trk.last_result.mode == "track"


def test_lockstep_latency_delays_release(rig) -> None:
    plant = _Plant()
    trk = LockstepVisionTracker(plant, rig, truth_calibration(rig), latency_s=0.025)
    with trk:
        log = _run(trk, plant, 100)
    first = next((t, s) for t, st, s in log if st is Status.OK)
    assert first[0] == pytest.approx(0.025) and first[1].t_capture == 0.0
    assert all(s is None for t, st, s in log if t < 0.025)
    for t, st, s in log:
        if st is Status.OK:
            assert t - s.t_capture == pytest.approx(0.025)


def test_lockstep_is_deterministic_and_skips_frames_it_steps_over(rig) -> None:
    def xs() -> list[np.ndarray]:
        plant = _Plant()
        trk = LockstepVisionTracker(plant, rig, truth_calibration(rig))
        with trk:
            return [s.x for _, st, s in _run(trk, plant, 100) if st is Status.OK]

    a, b = xs(), xs()
    assert len(a) == 10 and all(np.array_equal(p, q) for p, q in zip(a, b, strict=True))
    plant = _Plant()
    trk = LockstepVisionTracker(plant, rig, truth_calibration(rig))
    with trk:
        log = _run(trk, plant, 10, dt=0.025)  # a loop slower than the camera
    assert trk.skipped > 0
    assert [s.seq for _, st, s in log if st is Status.OK] == [0, 2, 5, 7, 10, 12, 15, 17, 20, 22]


def test_lockstep_dropped_frames_are_stale_with_fault_text() -> None:
    rig = SimStereoRig(drop_prob=0.5, seed=1)
    dropped = [rig.render((1.0, 1.0), frame=k) is None for k in range(30)]
    plant = _Plant()
    trk = LockstepVisionTracker(plant, rig, truth_calibration(rig))
    statuses, faults = [], []
    with trk:
        for k in range(30):  # one read per frame time
            plant.t = 0.01 * k
            statuses.append(trk.read(0.01 * k)[0])
            faults.append(trk.fault)
    assert 5 < sum(dropped) < 25
    assert statuses == [Status.STALE if d else Status.OK for d in dropped]
    for k, d in enumerate(dropped):
        assert faults[k] == (f"marker lost at t={0.01 * k:.3f} s (frame {k})" if d else "")
    assert trk.dropouts == sum(dropped)


def test_lockstep_argument_validation(rig) -> None:
    with pytest.raises(ValueError, match=r"rate_hz=0.0: allowed \[1, 1000\] Hz"):
        LockstepVisionTracker(_Plant(), rig, truth_calibration(rig), rate_hz=0.0)
    with pytest.raises(ValueError, match=r"latency_s=-0.1: allowed \[0, 1\] s"):
        LockstepVisionTracker(_Plant(), rig, truth_calibration(rig), latency_s=-0.1)


def _recorded(tmp_path: Path, rig: SimStereoRig, n: int) -> tuple[list, list[np.ndarray]]:
    plant = _Plant()
    pairs, truth = [], []
    for k in range(n):
        p = plant.at(0.01 * k)
        left, right = rig.render(p, frame=k)
        lp, rp = tmp_path / f"l{k:03d}.png", tmp_path / f"r{k:03d}.png"
        cv2.imwrite(str(lp), left)
        cv2.imwrite(str(rp), right)
        pairs.append((lp, rp))
        truth.append(p)
    return pairs, truth


def test_threaded_replay(tmp_path, rig) -> None:
    pairs, truth = _recorded(tmp_path, rig, 12)
    trk = ThreadedVisionTracker(ReplaySource(pairs, rate_hz=100.0), truth_calibration(rig))
    with trk:
        assert trk.wait_processed(12)
        st, s = trk.read(0.055)  # newest captured at or before t
        assert st is Status.OK and s.seq == 5
        assert np.linalg.norm(s.x - truth[5]) < 3e-4
        assert trk.read(0.055)[0] is Status.STALE
        st, s = trk.read(10.0)
        assert st is Status.OK and s.seq == 11
        assert trk.read(10.0) == (Status.STALE, s)
    trk.shutdown()  # idempotent
    assert trk.read(10.0) == (Status.ERROR, None)


def test_threaded_globs_replay_and_error_status(tmp_path, rig) -> None:
    _recorded(tmp_path, rig, 4)
    (tmp_path / "r002.png").write_bytes(b"garbage")
    src = ReplaySource.from_globs(str(tmp_path / "l*.png"), str(tmp_path / "r*.png"))
    trk = ThreadedVisionTracker(src, truth_calibration(rig))
    with trk:
        trk.wait_processed(4)
        st, s = trk.read(1.0)
        assert st is Status.ERROR
        assert "r002.png is unreadable" in trk.fault
        assert s is None


class _BlockingSource(FrameSource):
    """Delivers one pair, then blocks until released: a camera that stalls."""

    def __init__(self, pair: FramePair) -> None:
        self.pair = pair
        self.sent = False
        self.release = threading.Event()
        self.blocked = threading.Event()

    def read(self) -> FramePair | None:
        if not self.sent:
            self.sent = True
            return self.pair
        self.blocked.set()
        self.release.wait()
        return None


def test_threaded_read_never_waits_for_a_stalled_camera(rig) -> None:
    left, right = rig.render((1.0, 1.0), frame=0)
    src = _BlockingSource(FramePair(left, right, 0.0))
    trk = ThreadedVisionTracker(src, truth_calibration(rig))
    try:
        trk.configure()
        assert src.blocked.wait(10.0)  # the thread is now stuck inside the source
        results = []
        reader = threading.Thread(target=lambda: results.extend([trk.read(1.0), trk.read(2.0)]))
        reader.start()
        reader.join(10.0)
        assert not reader.is_alive()
        assert results[0][0] is Status.OK and results[1][0] is Status.STALE
    finally:
        src.release.set()
        trk.shutdown()


class _FakeCapture:
    """cv2.VideoCapture stand-in with scripted properties."""

    def __init__(self, opened: bool = True, size=(1280, 720), fps: float = 100.0) -> None:
        self.opened, self.size, self.fps = opened, size, fps
        self.released = False
        self.props: dict[int, float] = {}

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return self.opened

    def set(self, prop: int, value: float) -> bool:
        self.props[prop] = value
        return True

    def get(self, prop: int) -> float:
        return {
            cv2.CAP_PROP_FRAME_WIDTH: self.size[0],
            cv2.CAP_PROP_FRAME_HEIGHT: self.size[1],
            cv2.CAP_PROP_FPS: self.fps,
        }.get(prop, 0.0)

    def grab(self) -> bool:
        return True

    def retrieve(self):  # noqa: ANN201
        return True, np.zeros((self.size[1], self.size[0], 3), np.uint8)

    def release(self) -> None:
        self.released = True


def _factory(*caps: _FakeCapture):  # noqa: ANN202
    it = iter(caps)
    return lambda dev, api: next(it)


def test_camera_source_refusals() -> None:
    with pytest.raises(SourceError, match="camera 1 did not open"):
        CameraPairSource(capture_factory=_factory(_FakeCapture(), _FakeCapture(False))).open()
    slow = CameraPairSource(capture_factory=_factory(_FakeCapture(fps=30.0), _FakeCapture()))
    with pytest.raises(SourceError, match="camera 0 reports 30 frames/s; asked 100"):
        slow.open()
    small = CameraPairSource(capture_factory=_factory(_FakeCapture(size=(640, 480))))
    with pytest.raises(SourceError, match="delivers 640x480; asked 1280x720"):
        small.open()
    # reports 100 fps but delivers a pair every 1/30 s on the loop clock
    clock = iter(np.arange(0.0, 10.0, 1 / 30)).__next__
    lying = CameraPairSource(
        capture_factory=_factory(_FakeCapture(), _FakeCapture()), verify_frames=10, clock=clock
    )
    with pytest.raises(SourceError, match=r"deliver 3\d.\d frames/s measured over 10"):
        lying.open()
    with pytest.raises(ValueError, match=r"fps=0: allowed \(0, 1000\] Hz"):
        CameraPairSource(fps=0)


def test_camera_source_settings_and_gray_frames() -> None:
    a, b = _FakeCapture(), _FakeCapture()
    src = CameraPairSource(exposure=50.0, capture_factory=_factory(a, b), clock=lambda: 1.5)
    with src:
        fp = src.read()
        assert fp is not None and fp.left.shape == (720, 1280) and fp.t_capture == 1.5
    assert a.props[cv2.CAP_PROP_EXPOSURE] == 50.0 and a.props[cv2.CAP_PROP_FPS] == 100.0
    assert a.released and b.released


def test_threaded_tracker_configure_error_for_missing_camera(rig) -> None:
    src = CameraPairSource(capture_factory=_factory(_FakeCapture(False)))
    with pytest.raises(ConfigureError, match="camera 0 did not open"):
        ThreadedVisionTracker(src, truth_calibration(rig)).configure()


def test_replay_source_refusals(tmp_path) -> None:
    with pytest.raises(ImageInputError, match="no image pairs"):
        ReplaySource([])
    with pytest.raises(ImageInputError, match="does not exist"):
        ReplaySource([(tmp_path / "a.png", tmp_path / "b.png")])
    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((8, 8), np.uint8))
    with pytest.raises(ImageInputError, match="1 timestamps for 2 pairs"):
        ReplaySource([(tmp_path / "a.png",) * 2] * 2, timestamps_s=[0.0])


def test_cli_camera_that_does_not_open_exits_2(tmp_path, capsys) -> None:
    from paradapt.cli import EXIT_USAGE, main

    status = main(["calibrate", "--cameras", "98,99", "--json", str(tmp_path / "o.json")])
    assert status == EXIT_USAGE
    assert "camera 98 did not open" in capsys.readouterr().err


def test_camera_tracker_from_config(tmp_path, rig) -> None:
    from hal.tracker_vision import camera_tracker_from_config
    from vision.calibration import save
    from vision.errors import CalibrationFileError

    path = tmp_path / "c.yaml"
    save(path, truth_calibration(rig))
    caps = [_FakeCapture(), _FakeCapture()]
    trk = camera_tracker_from_config(
        {"calibration": str(path), "fps": 100, "exposure": 20}, capture_factory=_factory(*caps)
    )
    with trk:
        assert trk.wait_processed(3)
    assert caps[0].props[cv2.CAP_PROP_EXPOSURE] == 20.0 and caps[1].released
    assert trk.tracker.dropouts >= 3  # the fake cameras see no marker
    with pytest.raises(CalibrationFileError, match="is for 1280x720 images; the cameras "
                       "deliver 640x480"):  # fmt: skip
        camera_tracker_from_config({"calibration": str(path), "width": 640, "height": 480})
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['fsp'\]"):
        camera_tracker_from_config({"calibration": str(path), "fsp": 100})
    with pytest.raises(ValueError, match="'calibration' .* missing"):
        camera_tracker_from_config({})


def test_cli_live_capture_with_enter_key(tmp_path, monkeypatch, board_views, capsys) -> None:
    """`paradapt calibrate --cameras` grabs a view per Enter from the two cameras."""
    import vision.sources
    from paradapt.cli import EXIT_OK, main

    views = iter(board_views["charuco"])

    class _Cameras:
        def __init__(self, *args: object) -> None:
            self.args = args

        def open(self) -> None: ...

        def close(self) -> None: ...

        def read(self) -> FramePair:
            left, right = next(views)
            return FramePair(left, right, 0.0)

    monkeypatch.setattr(vision.sources, "CameraPairSource", _Cameras)
    monkeypatch.setattr("builtins.input", lambda prompt="": "")
    out = tmp_path / "live.json"
    status = main(["calibrate", "--cameras", "0,1", "--views", "8", "--grab", "enter",
                   "--json", str(out), "--save-views", str(tmp_path / "saved")])  # fmt: skip
    assert status == EXIT_OK
    assert len(sorted((tmp_path / "saved").glob("left_*.png"))) == 8
    assert "grabbed view 8/8" in capsys.readouterr().err
    import json

    assert json.loads(out.read_text())["rms_px"] < 0.3
