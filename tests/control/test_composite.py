"""The composite corrective term for elastic cables (control/composite.py): its sign and
units from known rates, the saturation after it, its refusals, and that with the gain 0 the
wrapped law's command is unchanged bit for bit."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from control.composite import Composite
from control.laws import EffortConfig
from control.robots import get_robot
from control.types import Command, Measurement, Reference

ROBOT = get_robot("kamal")
NOM = ROBOT.nominal_parameters()
X0 = np.array([0.05, -0.03])  # m, a pose inside the frame
EFFORT = EffortConfig(2.0, 80.0, 0.9, 0.1, (2.0, 2.0, 2.0), (80.0, 80.0, 80.0))
DT = 1e-3


class _Fixed:
    """A stand-in law: commands 20 N on every cable and ν = 0, whatever it measures."""

    robot = ROBOT
    effort = EFFORT
    name = "fixed"
    uses_velocity = False
    theta_k0 = tuple(NOM.kin)

    class _S(tuple):
        theta_k = tuple(NOM.kin)

    def init_state(self, t: float, dt: float, meas: Measurement, ref: Reference) -> Any:
        return self._S()

    def update(self, t: float, dt: float, meas: Measurement, ref: Reference,
               state: Any) -> tuple[Command, Any]:
        return Command(np.array([20.0, 20.0, 20.0]), np.zeros(2)), state


def _drive(law: Composite, q_rate: np.ndarray, xd: np.ndarray, ticks: int = 60,
           move: bool = False) -> Command:
    """``ticks`` control periods (60: the 100 Hz filter settled to 1e-16) with the encoders
    moving at ``q_rate`` (m/s per cable) and the reference's velocity ``xd`` (m/s); the
    estimated pose at X0, or moving with the reference and the encoders reading its cable
    lengths exactly (``move``: rigid cables, ``q_rate`` unused); the last command."""
    q0 = np.asarray(ROBOT.actuator_positions(X0, NOM), dtype=float)
    state = law.init_state(0.0, DT, Measurement(0.0, X0, q0), Reference(X0, xd, np.zeros(2)))
    cmd = None
    for k in range(1, ticks + 1):
        x = X0 + xd * k * DT if move else X0
        q = (np.asarray(ROBOT.actuator_positions(x, NOM), dtype=float) if move
             else q0 + q_rate * k * DT)
        meas = Measurement(k * DT, x, q)
        cmd, state = law.update(k * DT, DT, meas, Reference(x, xd, np.zeros(2)), state)
    assert cmd is not None
    return cmd


def test_a_drum_paying_out_faster_than_the_cable_gets_gain_times_rate_more_effort() -> None:
    """K_f = 500 N·s/m, the drum of cable 1 paying out at 10 mm/s, the end effector at rest:
    +5 N on cable 1 (N·s/m × m/s = N), the others unchanged."""
    law = Composite(_Fixed(), 500.0, 100.0)
    cmd = _drive(law, np.array([0.01, 0.0, 0.0]), np.zeros(2))
    np.testing.assert_allclose(cmd.u, [25.0, 20.0, 20.0], rtol=0, atol=1e-9)
    assert cmd.saturated == 0


def test_a_cable_stretched_by_the_end_effectors_motion_gets_less_effort() -> None:
    """The drums still, the reference moving at Ẋ_d through the estimated pose X0: the
    kinematic rate is each cable's l̇ = d/dt l(X0 + Ẋ_d t) (finite difference of the
    inverse kinematics, independent of the law's Jacobian), and the effort drops by K_f l̇
    where the cable lengthens (l̇ > 0): it is being stretched against a drum that stands."""
    xd = np.array([0.02, -0.01])
    h = 1e-7
    ldot = (np.asarray(ROBOT.actuator_positions(X0 + h * xd, NOM))
            - np.asarray(ROBOT.actuator_positions(X0 - h * xd, NOM))) / (2 * h)
    law = Composite(_Fixed(), 200.0, 100.0)
    cmd = _drive(law, np.zeros(3), xd)
    np.testing.assert_allclose(cmd.u, 20.0 - 200.0 * ldot, rtol=0, atol=1e-5)
    assert cmd.saturated == 0
    assert np.any(ldot > 1e-3) and np.any(ldot < -1e-3)  # both signs exercised


def test_a_drum_following_the_cable_exactly_gets_no_correction() -> None:
    xd = np.array([0.02, -0.01])
    h = 1e-7
    ldot = (np.asarray(ROBOT.actuator_positions(X0 + h * xd, NOM))
            - np.asarray(ROBOT.actuator_positions(X0 - h * xd, NOM))) / (2 * h)
    cmd = _drive(Composite(_Fixed(), 1000.0, 100.0), ldot, xd, move=True)
    # the backward difference is the rate half a period back: 1 µm/s of difference (1 mN)
    np.testing.assert_allclose(cmd.u, [20.0, 20.0, 20.0], rtol=0, atol=1e-3)


def test_the_sum_is_saturated_into_the_drive_limits_and_counted() -> None:
    cmd = _drive(Composite(_Fixed(), 1e4, 100.0), np.array([0.1, -0.1, 0.0]), np.zeros(2))
    np.testing.assert_allclose(cmd.u, [80.0, 2.0, 20.0])
    assert cmd.saturated == 2


def test_the_rate_filter_has_its_bandwidth() -> None:
    """A step of the drum's rate reaches 1 − e^(−2π f t) of its effect after t."""
    f = 20.0
    law = Composite(_Fixed(), 100.0, f)
    ticks = 8
    cmd = _drive(law, np.array([0.01, 0.0, 0.0]), np.zeros(2), ticks=ticks)
    expected = 1.0 - math.exp(-2 * math.pi * f * DT * ticks)
    assert cmd.u[0] - 20.0 == pytest.approx(100.0 * 0.01 * expected, rel=1e-9)


def test_with_the_gain_zero_the_wrapped_laws_command_is_unchanged_bit_for_bit() -> None:
    from paradapt.experiment import build
    from paradapt.scenario import load_scenario

    plain = build(load_scenario(overrides=["as_built.mode=none"])).law
    inner = build(load_scenario(overrides=["as_built.mode=none"])).law
    wrapped = Composite(inner, 0.0, 100.0)
    rng = np.random.default_rng(3)
    q0 = np.asarray(ROBOT.actuator_positions(X0, NOM), dtype=float)
    ref0 = Reference(X0, np.zeros(2), np.zeros(2))
    s1 = plain.init_state(0.0, DT, Measurement(0.0, X0, q0), ref0)
    s2 = wrapped.init_state(0.0, DT, Measurement(0.0, X0, q0), ref0)
    for k in range(1, 200):
        x = X0 + rng.normal(0, 1e-3, 2)
        meas = Measurement(k * DT, x, q0 + rng.normal(0, 1e-3, 3))
        ref = Reference(X0 + 1e-4 * k, rng.normal(0, 0.1, 2), rng.normal(0, 1.0, 2))
        c1, s1 = plain.update(k * DT, DT, meas, ref, s1)
        c2, s2 = wrapped.update(k * DT, DT, meas, ref, s2)
        assert list(map(float, c1.u)) == list(map(float, c2.u))
        assert s1.theta_k == s2.theta_k and s1.theta_m == s2.theta_m
        assert s1.hold_until_s == s2.hold_until_s and s1.saturations == s2.saturations


@pytest.mark.parametrize("args, needle", [
    ((-1.0, 100.0), ">= 0 N·s/m"),
    ((math.nan, 100.0), ">= 0 N·s/m"),
    ((10.0, 0.0), "> 0 Hz"),
])
def test_bad_settings_are_refused(args: tuple[float, float], needle: str) -> None:
    with pytest.raises(ValueError, match=needle):
        Composite(_Fixed(), *args)


def test_an_unknown_kinematic_source_is_refused_with_the_allowed_ones() -> None:
    with pytest.raises(ValueError, match="allowed: reference, observer"):
        Composite(_Fixed(), 10.0, 100.0, "camera")


def test_a_robot_without_cables_is_refused() -> None:
    class _Joint(_Fixed):
        robot = get_robot("diamond")

    with pytest.raises(ValueError, match="for elastic cables"):
        Composite(_Joint(), 10.0, 100.0)
