"""The plant engines a simulation can run on (scenario key ``plant.engine``).

* ``paradapt`` (default): :class:`sim_backend.plant.Plant`, the robot model's own
  ``forward_dynamics`` integrated by velocity Verlet or RK4 — fast, no dependency;
* ``mujoco``: the robot built as a MuJoCo model (:mod:`sim_backend.mujoco_plant` for cable
  robots, :mod:`sim_backend.mujoco_diamond` for the ARAS-Diamond) — an independent
  implementation of the same physics, to check that the controller does not merely agree
  with the equations it was derived from. Needs the optional ``mujoco`` extra.

Every backend that simulates the robot (``sim``, ``can``, ``serial``, ``cia402`` with
``--interface virtual``) builds its plant here, so each runs on either engine.
"""

from __future__ import annotations

from typing import Any

from control.robots.base import ParameterSet, RobotModel
from control.types import Vector

#: the engines, default first
ENGINES = ("paradapt", "mujoco")


def make_plant(robot: RobotModel, params: ParameterSet, x0: Vector, xdot0: Vector | None = None,
               substep_s: float = 5e-4, engine: str = "paradapt", effects: Any = None,
               initial_efforts: Vector | None = None) -> Any:
    """The simulated plant of ``robot`` with the true parameters ``params`` on ``engine``,
    with the plant effects ``effects`` (:class:`sim_backend.effects.PlantEffects`, None or
    all off: the rigid robot) starting in equilibrium with ``initial_efforts``.

    The effects (elastic cables, winch inertia, drive-train friction, torque lag, ...) are
    modelled on both engines: the own plant by :mod:`sim_backend.effects`, MuJoCo in its
    own terms (:mod:`sim_backend.mujoco_plant`, :mod:`sim_backend.mujoco_diamond`), both at
    the step the stiffest cable needs (:func:`sim_backend.effects.auto_substep`). An effect
    the MuJoCo model does not have is refused, naming its key, rather than run without it.

    Raises:
        ValueError: an unknown engine (the message lists the allowed ones), an effect the
            MuJoCo engine does not model, or a start that is not at rest with effects on.
        ImportError: ``mujoco`` without the MuJoCo package (the message says how to
            install it).
    """
    on = effects is not None and getattr(effects, "any", False)
    if on and xdot0 is not None:
        raise ValueError("a plant with effects starts at rest (xdot0 must be None)")
    if engine == "paradapt":
        if on:
            from sim_backend.effects import make_plant as make_effects_plant

            return make_effects_plant(robot, params, x0, substep_s, effects, initial_efforts)
        from sim_backend.plant import Plant

        return Plant(robot, params, x0, xdot0, substep_s=substep_s)
    if on and engine == "mujoco":
        from sim_backend.effects import auto_substep

        substep_s = auto_substep(robot, params, x0, effects, substep_s)
    else:
        effects, initial_efforts = None, None
    if engine == "mujoco":
        if getattr(robot, "actuator_kind", "") == "cable":
            from sim_backend.mujoco_plant import MujocoPlant

            return MujocoPlant(robot, params, x0, xdot0, substep_s=substep_s, effects=effects,
                               initial_efforts=initial_efforts)
        if robot.name == "diamond":
            from sim_backend.mujoco_diamond import MujocoDiamondPlant

            return MujocoDiamondPlant(robot, params, x0, xdot0, substep_s=substep_s,
                                      effects=effects, initial_efforts=initial_efforts)
        raise ValueError(f"plant.engine=mujoco has no MuJoCo model of robot {robot.name!r}; "
                         "it builds cable robots and the ARAS-Diamond")
    raise ValueError(f"plant.engine={engine!r} unknown; allowed: {', '.join(ENGINES)}")


def engine_of(scenario: Any) -> str:
    """The plant engine a scenario selects (``plant.engine``; ``paradapt`` when absent)."""
    section = getattr(scenario, "plant", None) or {}
    return str(section.get("engine", ENGINES[0]))
