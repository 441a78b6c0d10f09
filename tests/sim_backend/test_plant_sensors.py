"""The simulated plant and its sensor models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.robots.kamal import KamalOlMolk
from sim_backend.plant import Plant
from sim_backend.sensors import CameraModel, EncoderModel

ROBOT = KamalOlMolk()
TRUE = ROBOT.true_parameters()


def static_tensions(x: np.ndarray) -> np.ndarray:
    """Tensions that hold the end-effector still at x (J u = G with a mid internal force)."""
    a = ROBOT.jacobian_t(x, ROBOT.actuator_positions(x, TRUE), TRUE.kin)
    g = np.array([0.0, TRUE.dyn[0] * 9.81])
    u0 = a.T @ np.linalg.solve(a @ a.T, g)
    null = np.cross(a[0], a[1])
    null = null / null.sum()
    return u0 + null * (10.0 - u0.min()) / null[np.argmin(u0)]


def test_plant_holds_still_under_static_tensions() -> None:
    x = np.array([1.0, 0.8])
    p = Plant(ROBOT, TRUE, x)
    p.set_efforts(static_tensions(x))
    for _ in range(1000):
        p.advance(1e-3)
    np.testing.assert_allclose(p.x, x, atol=1e-9)


def test_plant_falls_freely_without_tension() -> None:
    p = Plant(ROBOT, TRUE, [1.0, 0.8])
    p.set_efforts([0.0, 0.0, 0.0])
    p.advance(0.1)
    assert p.x[1] == pytest.approx(0.8 - 0.5 * 9.81 * 0.01, abs=1e-9)


def test_cables_only_pull_and_saturate_at_the_rating() -> None:
    p = Plant(ROBOT, TRUE, [1.0, 0.8])
    p.set_efforts([-5.0, 200.0, float("nan")])
    assert p.efforts == (0.0, 80.0, 0.0)


@pytest.mark.parametrize("method,step,tol", [("verlet", 5e-4, 6e-7), ("rk4", 5e-4, 1e-10)])
def test_integrators_match_a_fine_reference(method: str, step: float, tol: float) -> None:
    """0.1 s under large unbalanced tensions; the fine reference is RK4 at 1 µs.
    (Verlet's 0.4 µm at 0.5 ms is a quarter of one encoder count.)"""
    x0 = [1.0, 0.8]
    u = [12.0, 9.0, 6.0]
    coarse = Plant(ROBOT, TRUE, x0, substep_s=step)
    fine = Plant(ROBOT, TRUE, x0, substep_s=1e-6)
    coarse.method, fine.method = method, "rk4"
    for p in (coarse, fine):
        p.set_efforts(u)
        for _ in range(100):
            p.advance(1e-3)
    np.testing.assert_allclose(coarse.x, fine.x, atol=tol)
    assert abs(coarse.x[1] - x0[1]) > 0.01  # it did move


def test_kamal_plant_uses_verlet() -> None:
    assert Plant(ROBOT, TRUE, [1.0, 0.8]).method == "verlet"


def test_encoder_quantisation_is_one_count_of_cable() -> None:
    enc = EncoderModel()
    assert enc.resolution == pytest.approx(2 * math.pi * 0.03 / 120_000)
    assert enc.resolution == pytest.approx(1.5708e-6, rel=1e-4)
    home = np.array([3.0, 3.0, 2.0])
    q = home + np.array([10.4, -3.6, 0.2]) * enc.resolution
    np.testing.assert_array_equal(enc.counts(q, home), [10, -4, 0])
    assert np.max(np.abs(enc.measure(q, home) - q)) <= 0.5 * enc.resolution + 1e-15


def test_camera_samples_at_its_rate_with_latency_and_noise() -> None:
    cam = CameraModel(rate_hz=100.0, noise_m=1e-4, latency_s=0.02, rng=np.random.default_rng(0))
    got = []
    for k in range(1000):
        t = k * 1e-3
        while cam.due(t):
            cam.capture(t, np.array([1.0, 0.8]))
        s = cam.deliver(t)
        if s is not None:
            got.append((t, s))
    times = np.array([t for t, _ in got])
    caps = np.array([s[0] for _, s in got])
    np.testing.assert_allclose(times - caps, 0.02, atol=1e-9)
    assert np.allclose(np.diff(caps), 0.01)
    noise = np.array([s[2] for _, s in got]) - [1.0, 0.8]
    assert 0.6e-4 < noise.std() < 1.4e-4


def test_camera_refuses_bad_settings() -> None:
    with pytest.raises(ValueError, match="rate_hz"):
        CameraModel(rate_hz=0.0)


def test_the_whole_period_verlet_is_the_substep_verlet_bit_for_bit() -> None:
    """Kamal.verlet_function (one call a period) against Plant._verlet2 (one accel call a
    substep), over 300 periods of changing tensions and 1–3 substeps."""
    rng = np.random.default_rng(5)
    for substep in (1e-3, 5e-4, 3.4e-4):
        one = Plant(ROBOT, TRUE, [1.0, 0.8], substep_s=substep)
        ref = Plant(ROBOT, TRUE, [1.0, 0.8], substep_s=substep)
        ref._verlet = None  # the per-substep path
        assert one._verlet is not None
        for _ in range(300):
            u = static_tensions(np.asarray(ref.x)) + rng.normal(0.0, 0.5, 3)
            one.set_efforts(u)
            ref.set_efforts(u)
            one.advance(1e-3)
            ref.advance(1e-3)
            assert one.x == ref.x and one.xdot == ref.xdot
        assert one.x != (1.0, 0.8)  # it moved


def test_camera_noise_drawn_in_blocks_is_the_per_frame_stream() -> None:
    a = CameraModel(rate_hz=1000.0, noise_m=1e-4, rng=np.random.default_rng(9))
    rng = np.random.default_rng(9)
    for k in range(3000):  # crosses the 1024-frame blocks
        a.capture(k * 1e-3, (1.0, 0.8))
        _, _, x = a.deliver(k * 1e-3)
        want = np.array([1.0, 0.8]) + rng.standard_normal(2) * 1e-4
        assert x == tuple(want.tolist())
