"""The "encoders_fit" position estimator (control/estimation.py) that the described robots'
default scenario uses: between 100 fps camera frames it propagates with the encoders
through the *estimated* Jacobian corrected by a map learnt from the frames, and blends the
camera in as a complementary filter. Checked against the truth of a described robot with
its anchors 5 % of the frame off: the sawtooth the wrong Ĵ leaves with "encoders" shrinks,
camera noise at rest is attenuated, and a NaN frame does not poison the estimate."""

from __future__ import annotations

import math

import numpy as np

from control.estimation import FUSE_GAIN, TaskEstimator
from paradapt.robotfile import load_robot
from tests.robots.conftest import SPATIAL8

RATE_HZ = 1000.0
FRAME_EVERY = 10  # 100 fps


def _wrong_anchors(robot) -> np.ndarray:  # noqa: ANN001
    rng = np.random.default_rng(1)
    kin = np.asarray(robot.true_parameters().kin, dtype=float)
    return kin + 0.05 * robot.frame_size_m * rng.choice([-1.0, 1.0], size=kin.size)


def _track(mode: str, path, noise_m: float, seconds: float = 4.0,  # noqa: ANN001
           nan_frame: int | None = None) -> np.ndarray:
    """Estimate − truth at every 1 kHz cycle of the last half of the run."""
    robot = load_robot(SPATIAL8)
    true = robot.true_parameters()
    theta = _wrong_anchors(robot)
    est = TaskEstimator(robot, mode)
    rng = np.random.default_rng(2)
    errs = []
    steps = int(seconds * RATE_HZ)
    for k in range(steps):
        t = k / RATE_HZ
        x = path(t)
        q = robot.actuator_positions(x, true)
        cam = None
        if k % FRAME_EVERY == 0:
            cam = x + rng.normal(scale=noise_m, size=x.size)
            if nan_frame is not None and k // FRAME_EVERY == nan_frame:
                cam = np.full(x.size, math.nan)
        try:
            xe = np.asarray(est.update(t, q, cam, t if cam is not None else None, theta))
        except ValueError:
            # a NaN frame: no Jacobian at a NaN pose (numpy's LinAlgError), as with
            # "encoders"; the loop turns it into a supervised stop. Here: carry on.
            assert nan_frame is not None and k // FRAME_EVERY == nan_frame
            continue
        if k >= steps // 2:
            errs.append(xe - x)
    return np.asarray(errs)


HOME = np.asarray(load_robot(SPATIAL8).home)


def _moving(t: float) -> np.ndarray:
    """A figure-eight of the spatial example's size at 0.25–0.3 m/s."""
    home = HOME
    w = 2 * math.pi / 2.5
    return home + np.array([0.12 * math.sin(w * t), 0.06 * math.sin(2 * w * t),
                            0.04 * math.sin(w * t), 0.02 * math.sin(w * t), 0.0,
                            0.02 * math.sin(2 * w * t)])


def test_fit_removes_most_of_the_wrong_jacobians_sawtooth() -> None:
    plain = _track("encoders", _moving, 0.0)
    fit = _track("encoders_fit", _moving, 0.0)
    rms_plain = np.sqrt(np.mean(plain[:, :3] ** 2))
    rms_fit = np.sqrt(np.mean(fit[:, :3] ** 2))
    assert rms_plain > 2e-5  # the sawtooth exists: 5 % anchor errors at ~0.3 m/s
    assert rms_fit < 0.5 * rms_plain, (rms_fit, rms_plain)  # measured: 0.37


def test_camera_noise_at_rest_is_attenuated_by_the_blend() -> None:
    sigma = 1e-4
    home = HOME
    plain = _track("encoders", lambda t: home, sigma, seconds=3.0)
    fit = _track("encoders_fit", lambda t: home, sigma, seconds=3.0)
    assert 0.8 * sigma < np.std(plain[:, 0]) < 1.2 * sigma  # holds each noisy frame
    expected = sigma * math.sqrt(FUSE_GAIN / (2.0 - FUSE_GAIN))  # 0.38 σ at α = 0.25
    assert np.std(fit[:, 0]) < 1.3 * expected, (np.std(fit[:, 0]), expected)


def test_a_nan_frame_does_not_poison_the_fit() -> None:
    """A NaN frame (a run stops on it: the estimator raises, as with "encoders") leaves the
    learnt map and the blend finite: the next good frames give the same accuracy."""
    errs = _track("encoders_fit", _moving, 0.0, seconds=4.0, nan_frame=150)
    assert np.all(np.isfinite(errs[-1000:]))
    assert np.sqrt(np.mean(errs[-1000:, :3] ** 2)) < 1e-4
