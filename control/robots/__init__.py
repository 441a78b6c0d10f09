"""Robot models: one module per robot. A new robot is a new file here.

``get_robot(name)`` returns the model instance for a registered name.
"""

from __future__ import annotations

from importlib import import_module

from control.robots.base import RobotModel

#: robot name -> "module:attribute" of a zero-argument factory
ROBOTS: dict[str, str] = {
    "kamal": "control.robots.kamal:KamalOlMolk",
    "diamond": "control.robots.diamond:ArasDiamond",
}


def get_robot(name: str, **kwargs: object) -> RobotModel:
    """Build the robot model registered as ``name``.

    Raises:
        ValueError: unknown name (the message lists the known ones).
    """
    try:
        target = ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; known robots: {sorted(ROBOTS)}") from None
    module, attr = target.split(":")
    return getattr(import_module(module), attr)(**kwargs)
