"""The ARAS-Diamond's compiled period also returns the joint angles at the new pose; the
encoders read those instead of evaluating the inverse kinematics again. They must be the
Python closure's values bit for bit, and the plant must fall back to it whenever its
pose did not come from the compiled period."""

from __future__ import annotations

import math

import numpy as np
import pytest

from control.robots import diamond as dia
from control.robots.diamond import ArasDiamond
from sim_backend.plant import Plant

KS = dia.compiled_kernels()
pytestmark = pytest.mark.skipif(
    KS is None, reason="numba is not installed (or PARADAPT_NO_NUMBA is set)")


def test_the_compiled_ik_is_the_python_one_bit_for_bit() -> None:
    robot = ArasDiamond()
    params = robot.nominal_parameters()
    py_ik = robot.actuator_function(params)
    alpha = math.atan2(1.0, float(params.kin[0]))
    consts = (math.cos(dia.BETA_RAD), math.cos(alpha), math.sin(alpha))
    rng = np.random.default_rng(5)
    poses = np.column_stack([rng.uniform(-math.pi, math.pi, 20000),
                             rng.uniform(0.05, math.pi / 2 - 0.05, 20000)])
    for phi, gam in poses.tolist():
        assert KS["ik"](phi, gam, *consts) == py_ik(phi, gam)  # type: ignore[operator]
    # where the Python closure refuses the pose, the kernel gives NaN
    for bad in ((0.3, 0.0), (0.3, -0.2), (0.3, math.pi), (0.3, 3.0)):
        with pytest.raises(ValueError):
            py_ik(*bad)
        assert all(math.isnan(v) for v in KS["ik"](*bad, *consts))  # type: ignore[operator]


def test_the_plant_reads_the_period_s_angles_and_recomputes_a_pose_set_elsewhere() -> None:
    robot = ArasDiamond()
    params = robot.nominal_parameters()
    py_ik = robot.actuator_function(params)
    p = Plant(robot, params, [0.2, 0.6])
    assert p.actuator_tuple() == py_ik(0.2, 0.6)  # no period yet: the closure
    p.set_efforts([0.05, -0.03])
    for _ in range(50):
        p.advance(1e-3)
        assert p._q_at is not None and p._q_at[0] is p.x  # from the period
        assert p.actuator_tuple() == py_ik(*p.x)
    p.x = (0.1, 0.7)  # set by hand: the cached angles belong to another pose
    assert p.actuator_tuple() == py_ik(0.1, 0.7)
