"""Identifiability analysis: a synthetic robot with a known answer, then ARAS-Diamond."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from control.identify import analyse, identifiability, sample_regressor
from control.robots.base import ParameterSet, RobotModel
from control.robots.diamond import ArasDiamond
from paradapt.cli import main


class GearedPendulum(RobotModel):
    """1-DOF pendulum behind a 2:1 gear: M = I_link + I_motor + 4 I_gear, G = mgl sin x.

    Known answer: rank 3; I_motor and I_gear only enter as I_link + I_motor + 4 I_gear;
    mgl and fv are identifiable; ``unused`` has no effect.
    """

    name = "pendulum"
    n = 1
    m = 1
    task_axes = ("q",)
    task_unit = "rad"
    actuator_kind = "revolute"
    kin_names = ()
    dyn_names = ("I_link", "I_motor", "I_gear", "mgl", "unused", "fv")
    effort_min = np.array([-1.0])
    effort_max = np.array([1.0])
    sample_box = (np.array([-3.0]), np.array([3.0]))

    def nominal_parameters(self) -> ParameterSet:
        return ParameterSet(kin=np.zeros(0), dyn=np.array([1.0, 0.5, 0.1, 2.0, 7.0, 0.3]))

    def true_parameters(self) -> ParameterSet:
        return self.nominal_parameters()

    def jt_terms(self, x: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.ones((1, 1)), np.zeros((0, 1, 1))

    def dyn_regressor(
        self, x: np.ndarray, xdot: np.ndarray, xi1: np.ndarray, xi2: np.ndarray
    ) -> np.ndarray:
        a = float(xi1[0])
        return np.array([[a, a, 4.0 * a, math.sin(float(x[0])), 0.0, float(xdot[0])]])

    def forward_dynamics(
        self, x: np.ndarray, xdot: np.ndarray, u: np.ndarray, params: ParameterSet
    ) -> np.ndarray:
        i_l, i_m, i_g, mgl, _, fv = params.dyn
        return np.array([(u[0] - mgl * math.sin(x[0]) - fv * xdot[0]) / (i_l + i_m + 4 * i_g)])

    def actuator_positions(self, x: np.ndarray, params: ParameterSet) -> np.ndarray:
        return np.asarray(x, dtype=float)


def test_synthetic_robot_gives_the_known_answer() -> None:
    rep = identifiability(GearedPendulum(), samples=50, seed=0)
    assert rep.rank == 3
    assert rep.base == ("I_link", "mgl", "fv")
    assert rep.no_effect == ("unused",)
    assert rep.dependent == ("I_motor", "I_gear")
    assert set(rep.combinations) == {"I_link", "mgl", "fv"}
    assert rep.combinations["I_link"] == pytest.approx({"I_motor": 1.0, "I_gear": 4.0}, rel=1e-9)
    assert rep.combinations["mgl"] == {} and rep.combinations["fv"] == {}
    assert rep.singular_values.shape == (6,)
    assert rep.singular_values[2] > 1e3 * rep.tolerance > 1e3 * rep.singular_values[3]
    text = rep.format()
    assert "numerical rank: 3" in text
    assert "I_link + 1*I_motor + 4*I_gear" in text
    assert "not identifiable): unused" in text


def test_reordering_changes_the_base_not_the_rank() -> None:
    """Greedy selection keeps the first independent column: I_gear first makes it the base."""
    w = sample_regressor(
        GearedPendulum(), 30, np.random.default_rng(1), np.array([-3.0]), np.array([3.0])
    )
    names = GearedPendulum.dyn_names
    order = [2, 0, 1, 3, 4, 5]
    rep = analyse(w[:, order], tuple(names[i] for i in order))
    assert rep.rank == 3 and rep.base == ("I_gear", "mgl", "fv")
    assert rep.combinations["I_gear"] == pytest.approx({"I_link": 0.25, "I_motor": 0.25})


@pytest.fixture(scope="module")
def diamond_reports() -> list:
    robot = ArasDiamond()
    return [identifiability(robot, samples=100, seed=s) for s in (0, 1, 2)]


def test_diamond_rank_is_19_of_38_and_stable_across_seeds(diamond_reports: list) -> None:
    for rep in diamond_reports:
        assert rep.rank == 19  # 17 rigid-body combinations + 2 friction coefficients
        sv = rep.singular_values
        assert sv[18] > 1e-3 * sv[0] and sv[19] < 1e-12 * sv[0]  # a gap of > 9 decades
        assert rep.notes == []
    first = diamond_reports[0]
    for rep in diamond_reports[1:]:
        assert rep.base == first.base
        assert rep.no_effect == first.no_effect
        for b, terms in first.combinations.items():
            assert rep.combinations[b] == pytest.approx(terms, rel=1e-7, abs=1e-9)


def test_diamond_identifiable_structure(diamond_reports: list) -> None:
    rep = diamond_reports[0]
    # the proximal links turn about the base axis z: only I_zz and the first moments
    # across z reach the dynamics
    assert rep.no_effect == (
        "m1rho1_z", "I1_xx", "I1_xy", "I1_xz", "I1_yy", "I1_yz",
        "m2rho2_z", "I2_xx", "I2_xy", "I2_xz", "I2_yy", "I2_yz",
    )  # fmt: skip
    assert "fv_phi" in rep.base and "fv_gamma" in rep.base
    assert rep.combinations["I3_zz"] == pytest.approx({"I4_zz": 1.0})
    c = math.sqrt(0.5)
    assert rep.combinations["m1rho1_x"] == pytest.approx({"m3rho3_z": c, "m4rho4_x": c})
    assert len(rep.dependent) == 38 - 19 - 12


def test_diamond_null_directions_leave_the_dynamics_unchanged(diamond_reports: list) -> None:
    """Moving θ along each reported null direction changes Y_m θ by nothing (fresh samples)."""
    rep = diamond_reports[0]
    robot = ArasDiamond()
    names = list(robot.dyn_names)
    w = sample_regressor(robot, 60, np.random.default_rng(99), *robot.sample_box)
    theta = robot.true_parameters().dyn
    y_ref = w @ theta
    null_dirs = []
    for dep in rep.dependent + rep.no_effect:
        direction = np.zeros(len(names))
        direction[names.index(dep)] = 1.0
        for b, terms in rep.combinations.items():
            if dep in terms:
                direction[names.index(b)] = -terms[dep]
        null_dirs.append(direction)
    for direction in null_dirs:
        np.testing.assert_allclose(w @ (theta + 0.01 * direction), y_ref, rtol=0, atol=1e-13)
    # and a base parameter moved alone does change the dynamics
    moved = theta.copy()
    moved[names.index("I3_zz")] += 0.01
    assert np.abs(w @ moved - y_ref).max() > 1e-3


def test_refusals() -> None:
    robot = ArasDiamond()
    with pytest.raises(ValueError, match="need samples >= 19"):
        identifiability(robot, samples=18)
    with pytest.raises(ValueError, match="samples must be an integer"):
        identifiability(robot, samples=20.5)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"rank_rtol = 0.0 must be in \(0, 1\)"):
        identifiability(robot, rank_rtol=0.0)
    with pytest.raises(ValueError, match="x_low < x_high"):
        identifiability(robot, x_low=np.array([1.0, 1.0]), x_high=np.array([0.0, 1.2]))
    with pytest.raises(ValueError, match="inside the diamond workspace"):
        identifiability(robot, x_low=np.array([0.0, 1.6]), x_high=np.array([1.0, 3.0]))
    bare = GearedPendulum()
    bare.sample_box = None  # type: ignore[assignment]
    with pytest.raises(ValueError, match="has no sample_box"):
        identifiability(bare)
    with pytest.raises(ValueError, match=r"shape \(rows, 6\)"):
        analyse(np.zeros((4, 5)), GearedPendulum.dyn_names)
    with pytest.raises(ValueError, match="regressor is zero"):
        analyse(np.zeros((4, 6)), GearedPendulum.dyn_names)


def test_cli_prints_the_rank_and_writes_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "ident.json"
    assert main(["identify", "--robot", "diamond", "--samples", "60", "--seed", "4",
                 "--json", str(out)]) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert "robot: diamond" in text and "numerical rank: 19" in text
    assert "I3_zz + 1*I4_zz" in text
    data = json.loads(out.read_text())
    assert data["robot"] == "diamond" and data["rank"] == 19 and data["n_params"] == 38
    assert data["samples"] == 60 and data["seed"] == 4
    assert len(data["singular_values"]) == 38
    assert data["combinations"]["I3_zz"]["terms"] == pytest.approx({"I4_zz": 1.0})


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--samples", "0"], "--samples 0 must be in [1, 100000]"),
        (["--samples", "10"], "need samples >= 19"),
        (["--seed", "-1"], "--seed -1 must be >= 0"),
        (["--robot", "delta"], "--robot 'delta' unknown"),
    ],
)
def test_cli_refuses_bad_arguments(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["identify", *argv]) == 2
    assert message in capsys.readouterr().err
