"""The controller's starting point: the initial estimates and the projection boxes.

Both are formed from the robot's *nominal* parameters (what the user knows): the
estimates start at nominal·(1 + ``initial_error``), the boxes are centred on nominal.
Used by :func:`paradapt.experiment.build` and by a robot file's pre-start check
(:mod:`paradapt.robotfile`), which must agree.
"""

from __future__ import annotations

import numpy as np

from control.projection import box_about_nominal
from control.robots.base import ParameterSet, RobotModel
from paradapt.errors import ScenarioError


def initial_estimates(robot: RobotModel, true: ParameterSet,
                      errors: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """The parameters ``true`` scaled by (1 + error); :func:`build` passes the *nominal*
    ones (what the user knows), so ``initial_error`` is an offset from nominal.

    ``errors`` names parameters individually; ``default_kin`` / ``default_dyn`` apply to
    every kinematic / dynamic parameter not named (0 when absent).
    """
    names = robot.kin_names + robot.dyn_names
    unknown = sorted(set(errors) - set(names) - {"default_kin", "default_dyn"})
    if unknown:
        raise ScenarioError(f"initial_error names unknown parameter(s) {unknown}; "
                            f"{robot.name} has {list(names)} (or default_kin, default_dyn)")
    dk = errors.get("default_kin", 0.0)
    dd = errors.get("default_dyn", 0.0)
    scale = getattr(robot, "error_scale", None)
    if scale is not None:  # described robots: errors are fractions of each parameter's scale
        err = np.array([errors.get(k, dk) for k in robot.kin_names]
                       + [errors.get(k, dd) for k in robot.dyn_names])
        return (true.kin + err[:len(true.kin)] * scale[:len(true.kin)],
                true.dyn + err[len(true.kin):] * scale[len(true.kin):])
    kin = np.array([v * (1 + errors.get(k, dk)) for k, v in zip(robot.kin_names, true.kin,
                                                                  strict=True)])
    dyn = np.array([v * (1 + errors.get(k, dd)) for k, v in zip(robot.dyn_names, true.dyn,
                                                                  strict=True)])
    return kin, dyn


def projection_boxes(robot: RobotModel, nominal: ParameterSet, proj: dict[str, float],
                     k0: np.ndarray, m0: np.ndarray
                     ) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The boxes of θ_k and θ_m: nominal·(1 ± ``projection.kinematic`` / ``.dynamic``), an
    entry of nominal 0 ± ``projection.zero_halfwidth``. An initial estimate outside its box
    is refused (the projection would move it before the first cycle)."""
    zero = float(proj.get("zero_halfwidth", 0.0))
    scale = getattr(robot, "error_scale", None)
    if scale is not None:
        # described robots (anchor coordinates may be 0): nominal ± fraction·scale of each
        # parameter (the frame size for anchors; mass, m·r, m·r² for the dynamics)
        nk = len(nominal.kin)
        fk, fm = float(proj["kinematic"]), float(proj["dynamic"])
        box_k = (nominal.kin - fk * scale[:nk], nominal.kin + fk * scale[:nk])
        box_m = (nominal.dyn - fm * scale[nk:], nominal.dyn + fm * scale[nk:])
    else:
        box_k = box_about_nominal(nominal.kin, float(proj["kinematic"]), zero)
        box_m = box_about_nominal(nominal.dyn, float(proj["dynamic"]), zero)
    for names, init, (lo, hi), key in ((robot.kin_names, k0, box_k, "kinematic"),
                                       (robot.dyn_names, m0, box_m, "dynamic")):
        for name, v, a, b in zip(names, init, lo, hi, strict=True):
            if not a - 1e-12 <= v <= b + 1e-12:
                raise ScenarioError(
                    f"initial estimate {name}={v:.6g} lies outside its projection box "
                    f"[{a:.6g}, {b:.6g}] (nominal ± projection.{key}"
                    f"{' or ± projection.zero_halfwidth' if a == -b else ''}); widen the box "
                    "or reduce initial_error")
    return box_k, box_m
