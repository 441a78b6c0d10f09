"""The interface every robot model implements.

A robot is described in the paper's terms:

* dynamics (1): ``M(X) Ẍ + C(X, Ẋ) Ẋ + G(X) + F_v Ẋ = Jᵀ(X) u``;
* the dynamic regressor (p4): ``M ξ1 + C(X, Ẋ) ξ2 + G + F_v Ẋ = Y_m(ξ1, ξ2, Ẋ, X) θ_m``;
* the kinematic regressor (13), with a known part ``Y_0`` allowed:
  ``Jᵀ = Y_0 + Σ_i θ_k,i Y_k,i`` with ``Y_0, Y_k,i ∈ R^{n×m}``, evaluated from the
  *measured* task position X and actuator positions q (for cable robots the
  measured lengths make the factorisation (6) an affine function of θ_k).

The controllers in :mod:`control.laws` only use this interface; the simulator in
:mod:`sim_backend` also uses ``forward_dynamics`` and ``actuator_positions`` with the
robot's *true* parameters.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class ParameterSet:
    """A named set of kinematic θ_k and dynamic θ_m parameters (SI units)."""

    kin: np.ndarray
    dyn: np.ndarray

    def as_dict(self, model: RobotModel) -> dict[str, float]:
        """Name -> value, kinematic names first."""
        out = {k: float(v) for k, v in zip(model.kin_names, self.kin, strict=True)}
        out.update({k: float(v) for k, v in zip(model.dyn_names, self.dyn, strict=True)})
        return out


class RobotModel(ABC):
    """A parallel robot with n task coordinates and m actuators (m ≥ n)."""

    #: short registry name, e.g. "kamal"
    name: str
    #: task-space dimension n and actuator count m
    n: int
    m: int
    #: names of the task axes, e.g. ("x", "y"); unit of the task coordinates ("m" or "rad")
    task_axes: tuple[str, ...]
    task_unit: str
    #: "cable" (effort = tension, N, pull only) or "revolute" (effort = torque, N·m)
    actuator_kind: str
    #: names of θ_k (length ℓ) and θ_m (length c), in regressor column order
    kin_names: tuple[str, ...]
    dyn_names: tuple[str, ...]
    #: SI unit of each parameter (for plots and reports), name -> unit text
    param_units: dict[str, str] = {}
    #: actuator effort limits, shape (m,) each (N or N·m)
    effort_min: np.ndarray
    effort_max: np.ndarray

    # --- parameter sets -------------------------------------------------------
    @abstractmethod
    def nominal_parameters(self) -> ParameterSet:
        """The paper's nominal parameters."""

    @abstractmethod
    def true_parameters(self) -> ParameterSet:
        """The parameters the simulated plant uses (the "real robot")."""

    # --- control-side model -----------------------------------------------------
    @abstractmethod
    def jt_terms(self, x: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Kinematic regressor of Jᵀ at measured (x, q).

        Returns:
            (Y0, Yk) with Y0 of shape (n, m) and Yk of shape (ℓ, n, m) such that
            ``Jᵀ = Y0 + Σ_i θ_k[i] Yk[i]``.
        Raises:
            ValueError: (x, q) is outside the model's domain (singular pose).
        """

    def jacobian_t(self, x: np.ndarray, q: np.ndarray, kin: np.ndarray) -> np.ndarray:
        """Jᵀ(x, q; θ_k), shape (n, m)."""
        y0, yk = self.jt_terms(x, q)
        return y0 + np.tensordot(kin, yk, axes=1)

    @abstractmethod
    def dyn_regressor(
        self, x: np.ndarray, xdot: np.ndarray, xi1: np.ndarray, xi2: np.ndarray
    ) -> np.ndarray:
        """Y_m of p4, shape (n, c): ``M(x) ξ1 + C(x, ẋ) ξ2 + G(x) + F_v ẋ = Y_m θ_m``."""

    # --- plant-side model -------------------------------------------------------
    @abstractmethod
    def forward_dynamics(
        self, x: np.ndarray, xdot: np.ndarray, u: np.ndarray, params: ParameterSet
    ) -> np.ndarray:
        """Ẍ of (1) for effort u with the given (true) parameters."""

    @abstractmethod
    def actuator_positions(self, x: np.ndarray, params: ParameterSet) -> np.ndarray:
        """Actuator positions q (m or rad) at task position x: inverse kinematics."""

    def model_bounds(self, dyn_lo: np.ndarray, dyn_hi: np.ndarray) -> dict[str, float]:
        """λ_min/λ_max of M, κ_c and f_v bounds over the parameter box, for
        :mod:`control.stability`. Robots override; the default is NaN (not checked)."""
        nan = float("nan")
        return {"lambda_min_M": nan, "lambda_max_M": nan, "kappa_c": nan,
                "fv_min": 0.0, "fv_max": 0.0}

    def axis_units(self) -> tuple[str, ...]:
        """The unit of each task axis, "m" (position) or "rad" (orientation): the supervisor
        takes its per-axis limits (``safety.max_error_m`` / ``_rad``, the start tolerance)
        by it. Default: ``task_unit`` on every axis; robots with both kinds override."""
        return (self.task_unit,) * self.n

    def workspace_box(self, margin: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(lo, hi) task-space box the supervisor keeps the robot in, ``margin`` inside the
        model's limits (SI). Default: unbounded."""
        return (-math.inf,) * self.n, (math.inf,) * self.n

    def workspace_ok(self, x: np.ndarray) -> bool:
        """True when x is inside the model's valid workspace (default: finite)."""
        return bool(np.all(np.isfinite(x)))
